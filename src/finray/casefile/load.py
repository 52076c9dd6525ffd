"""Reading, overriding and writing case files.

``load_case(source, overrides, quick)`` reads TOML (a path, or the text itself),
applies the ``[quick]`` table when asked, then the dotted-key overrides
(``--set domain.cells_per_length=48``), and validates the result (once, so ``--set`` may
replace a field that is wrong in the file) against
:class:`~finray.casefile.schema.CaseSpec`; with ``[quick]`` applied, the case as the full run
reads it (the file and the ``--set`` values) is validated too, so that the quick table does not
hide a wrong field that it replaces. Every problem is raised as one
:class:`~finray.errors.CaseError` whose lines name the field, the value and what
was expected; nothing is ever evaluated as code (values of ``--set`` are read as
TOML literals, else as strings).
"""

from __future__ import annotations

import copy
import re
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from pydantic import ValidationError

from finray.casefile.messages import closest, field_path, format_errors
from finray.casefile.schema import CaseSpec
from finray.errors import CaseError

__all__ = ["load_case", "read_case", "apply_overrides", "parse_value", "split_key", "dump_case",
           "shipped_cases", "shipped_case_text", "is_case_path"]


def is_case_path(text: str) -> bool:
    """True when ``text`` names a case file rather than a shipped case."""
    return str(text).endswith(".toml") or Path(text).is_file()


def _is_file_source(source) -> bool:
    """A case given as a path (a one-line string or a Path), not as TOML text."""
    return isinstance(source, Path) or "\n" not in str(source)


def read_case(source: str | Path, label: str | None = None) -> tuple[dict, str]:
    """``(raw table, label)`` of a case file given as a path or as TOML text."""
    if _is_file_source(source):
        path = Path(source)
        label = label or f"case file {path}"
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise CaseError(f"{label}: no such file") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise CaseError(f"{label}: cannot be read ({exc})") from None
    else:
        text, label = str(source), label or "case file"
    try:
        return tomllib.loads(text), label
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(f"{label}: TOML syntax error: {exc}") from None


def parse_value(text: str) -> Any:
    """A ``--set`` value: a TOML literal (number, bool, string, array, inline table), else a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_overrides(items) -> dict:
    """``--set key=value`` items as an overrides dict (values by :func:`parse_value`)."""
    out = {}
    for item in items or []:
        if "=" not in item:
            raise CaseError(f"--set expects key=value, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = parse_value(v.strip())
    return out


_PART = re.compile(r"^([^.\[\]]+)((?:\[(?:\d+|\*)\])*)$")

#: ``[*]`` in a dotted key: every entry of that list
EVERY = "*"


def split_key(key: str) -> list:
    """``"bodies[1].hinge.law.amplitude"`` (or ``bodies.1...``) -> ``["bodies", 1, "hinge", ...]``.

    ``[*]`` (or ``.*``) stands for every entry of a list and stays ``"*"`` in the result.
    """
    out: list = []
    for part in key.strip().split("."):
        m = _PART.match(part)
        if not m:
            raise CaseError(f"--set {key}: expected a dotted key such as bodies[1].hinge.law.amplitude")
        name, idx = m.groups()
        out.append(int(name) if name.isdigit() else name)
        out.extend(int(i) if i.isdigit() else EVERY for i in re.findall(r"\d+|\*", idx))
    return out


def _entry_names(items: list) -> list:
    """The ``name`` of each entry of a list of tables, by position (None where it has none)."""
    return [e.get("name") if isinstance(e, dict) else None for e in items]


def _lookup(tree: Any, parts: list) -> tuple[bool, Any]:
    """``(True, node)`` at ``parts`` in ``tree`` (lists indexed by position or entry name), else
    ``(False, None)``."""
    cur = tree
    for p in parts:
        if isinstance(cur, list) and isinstance(p, str):
            names = _entry_names(cur)
            p = names.index(p) if p in names else len(cur)
        if isinstance(cur, list) and isinstance(p, int) and 0 <= p < len(cur):
            cur = cur[p]
        elif isinstance(cur, dict) and isinstance(p, str) and p in cur:
            cur = cur[p]
        else:
            return False, None
    return True, cur


def _expand_every(tree: dict, parts: list, key: str, what: str) -> list[list]:
    """The concrete keys of a key with ``[*]``: one per entry of that list whose entry already
    holds the key's parent table (``bodies[*].hinge.law.ramp`` skips a body without a hinge)."""
    if EVERY not in parts:
        return [parts]
    i = parts.index(EVERY)
    found, items = _lookup(tree, parts[:i])
    if not found or not isinstance(items, list):
        raise CaseError(f"{what} {key}: [*] needs a list of entries at {field_path(parts[:i]) or 'the case'}")
    keys = [k for j in range(len(items)) for k in _expand_every(tree, parts[:i] + [j] + parts[i + 1:], key, what)
            if _lookup(tree, k[:-1])[0]]
    if not keys:
        rest = field_path(parts[i + 1:-1]) or "a table"
        raise CaseError(f"{what} {key}: no entry of {field_path(parts[:i])} has {rest}")
    return keys


def apply_overrides(raw: dict, overrides: Mapping[str, Any], what: str = "--set") -> dict:
    """A copy of ``raw`` with each dotted key set to its value (creating tables on the way).

    A list of tables may also be indexed by the ``name`` of an entry (``bodies.B1.hinge``), or
    by ``[*]`` for every entry that holds the rest of the key's tables (no table is created
    there: ``bodies[*].hinge.law.conversion`` sets the law of every body with a hinge).
    """
    out = copy.deepcopy(raw)
    for key, value in overrides.items():
        for parts in _expand_every(out, split_key(key), key, what):
            _set_at(out, parts, copy.deepcopy(value), key, what)
    return out


def _set_at(out: dict, parts: list, value: Any, key: str, what: str) -> None:
    cur: Any = out
    for i, p in enumerate(parts):
        last = i == len(parts) - 1
        here = field_path(parts[:i]) or "the case"
        if isinstance(cur, list):
            if isinstance(p, str):
                names = _entry_names(cur)
                if p not in names:
                    hint = closest(p, [n for n in names if n])
                    raise CaseError(f"{what} {key}: {here} has no entry named {p!r}"
                                    + (f"; did you mean {hint!r}?" if hint else ""))
                p = names.index(p)
            if not 0 <= p < len(cur):
                raise CaseError(f"{what} {key}: {here} has {len(cur)} entries (indices 0..{len(cur) - 1})")
            if last:
                cur[p] = value
            else:
                cur = cur[p]
        elif isinstance(cur, dict):
            if isinstance(p, int):
                raise CaseError(f"{what} {key}: {here} is a table, not a list (no index [{p}])")
            if last:
                cur[p] = value
            else:
                if p not in cur:
                    cur[p] = {}
                cur = cur[p]
        else:
            raise CaseError(f"{what} {key}: {here} = {cur!r} is a value, not a table")


def quick_overrides(table: Mapping[str, Any], prefix: str = "") -> dict:
    """The ``[quick]`` table as dotted-key overrides.

    TOML reads an unquoted dotted key (``domain.cells_per_length = 16``) or a sub-table
    (``[quick.domain]``) as a nested table; each of its entries is one override of the case's
    table of that name, so the rest of that table is kept. A quoted key (``"domain.h" = 0.01``,
    ``"bodies[1].hinge.law" = {type = "sine", ...}``) sets its value whole, as ``--set`` does.
    """
    out: dict = {}
    for key, value in table.items():
        plain = _PART.match(key) is not None and "[" not in key
        path = f"{prefix}.{key}" if prefix else key
        if plain and isinstance(value, dict) and value:
            out.update(quick_overrides(value, path))
        else:
            out[path] = value
    return out


def _validate(raw: dict, label: str, note: str = "") -> CaseSpec:
    try:
        return CaseSpec.model_validate(raw)
    except ValidationError as exc:
        lines = format_errors(exc, raw, CaseSpec)
        if len(lines) == 1:
            raise CaseError(f"{label}{note}: {lines[0]}") from None
        raise CaseError(f"{label}{note}: {len(lines)} errors\n" + "\n".join("  " + m for m in lines)) from None


def load_case(source: str | Path, overrides: Mapping[str, Any] | None = None, quick: bool = False,
              label: str | None = None) -> CaseSpec:
    """Read, override and validate a case file (see module docstring).

    A relative mesh ``file`` is taken from the case file's folder when it is there, else from
    the current directory; the spec holds the path it found (the run folder's ``case.toml``
    then names the same file)."""
    raw, label = read_case(source, label)
    folder = Path(source).parent if _is_file_source(source) else None
    table = raw.get("quick")
    note = ""
    full = None  # the case as it runs without --quick (with the --set values), when --quick changes it
    try:
        if quick and isinstance(table, dict) and table:
            full = apply_overrides(raw, overrides, what="--set") if overrides else raw
            raw = apply_overrides(raw, quick_overrides(table), what="[quick]")
            note = " (with --quick)"
        if overrides:
            raw = apply_overrides(raw, overrides)
            note += " (with --set)"
    except CaseError as exc:
        raise CaseError(f"{label}: {exc}") from None
    # validated with the overrides applied: a field that --set replaces may be wrong in the file
    # (a case file that only runs with its --set values is still rejected without them)
    spec = _validate(_resolve_mesh_files(raw, folder), label, note)
    if full is not None:
        # a field the [quick] table replaces must still be right for the full run: a typo there
        # is reported by the quick smoke test, not only when the long run starts
        _validate(_resolve_mesh_files(full, folder), label,
                  " (without --quick, with --set)" if overrides else " (without --quick)")
    return spec


def _resolve_mesh_files(raw, folder: Path | None):
    """A copy of ``raw`` whose relative mesh ``file`` entries found in ``folder`` name that file."""
    if isinstance(raw, list):
        return [_resolve_mesh_files(v, folder) for v in raw]
    if not isinstance(raw, dict):
        return raw
    out = {k: _resolve_mesh_files(v, folder) for k, v in raw.items()}
    f = out.get("file")
    if folder is not None and out.get("type") == "mesh" and isinstance(f, str) and not Path(f).is_absolute():
        candidate = folder / f
        if candidate.is_file():
            out["file"] = str(candidate.resolve())
    return out


def dump_case(spec: CaseSpec, header: str | None = None, keep_quick: bool = False) -> str:
    """The case as TOML text: every field explicit, so that it rebuilds the same set-up."""
    import tomli_w

    data = _type_first(spec.model_dump(mode="python", exclude_none=True))
    if not keep_quick:
        data.pop("quick", None)
    text = tomli_w.dumps(data)
    if header:
        text = "".join(f"# {line}\n" for line in header.splitlines()) + "\n" + text
    return text


def _type_first(x):
    """Tables with their ``type`` key first (``{type = "ellipse", length = 1.0, ...}``)."""
    if isinstance(x, dict):
        keys = (["type"] if "type" in x else []) + [k for k in x if k != "type"]
        return {k: _type_first(x[k]) for k in keys}
    if isinstance(x, list):
        return [_type_first(v) for v in x]
    return x


def shipped_cases() -> dict[str, str]:
    """Shipped case files by case name (the file stem): ``name -> file name``."""
    folder = resources.files("finray.cases")
    return {p.name[:-5]: p.name for p in sorted(folder.iterdir(), key=lambda p: p.name)
            if p.name.endswith(".toml")}


def shipped_case_text(name: str) -> str:
    files = shipped_cases()
    if name not in files:
        hint = closest(name, list(files))
        raise CaseError(f"no shipped case file {name!r}" + (f" (did you mean {hint!r}?)" if hint else "")
                        + f"; shipped: {', '.join(files) or 'none'}")
    return resources.files("finray.cases").joinpath(files[name]).read_text(encoding="utf-8")
