"""Parameter files: the shipped cases that are built in Python (the fluid validation flows,
``flapping-plate``, ``oscillating-cylinder``, ``three-link-vacuum``) as human-readable TOML.

Such a file names the case and gives its parameters; nothing in it is evaluated as code::

    case = "cylinder-re100"

    [parameters]          # the run's parameters (any left out keep the case's defaults)
    res = 20
    t_end = 150.0

    [quick]               # what --quick changes
    res = 8

``finray new NAME`` writes one with every default (:func:`parameter_text`); ``finray run
FILE.toml`` reads it (:func:`load_parameters`): the keys are checked against the case's
parameters by a pydantic model made from their defaults (the type of each default; unknown
keys named with a did-you-mean), then by the case's own checks, as ``--set`` values are. The
run folder keeps the resolved parameters as ``parameters.toml``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

from pydantic import BaseModel, ConfigDict, StrictBool, StrictInt, ValidationError, create_model

from finray.errors import CaseError

__all__ = ["PARAMETERS_FILE", "is_parameter_file", "parameter_text", "load_parameters", "write_parameters"]

#: the resolved parameters of a run of a Python-built case, in its run folder
PARAMETERS_FILE = "parameters.toml"


def is_parameter_file(raw: Mapping) -> bool:
    """True when a parsed TOML table is a parameter file (a top-level ``case`` key) rather than a
    case file (bodies, fluid, domain, ...)."""
    return "case" in raw


def _field(value: Any):
    """The pydantic type of a parameter from its default: whole numbers stay whole, a number
    accepts an integer, true/false only a boolean, a list a list of the same kind."""
    if isinstance(value, bool):
        return StrictBool
    if isinstance(value, int):
        return StrictInt
    if isinstance(value, float):
        return float
    if isinstance(value, (list, tuple)):
        inner = _field(value[0]) if value else Any
        return list[inner]
    if isinstance(value, str):
        return str
    return Any


def _models(case) -> tuple[type[BaseModel], type[BaseModel]]:
    """The schema of ``case``'s parameter file: the whole file, and its parameter table."""
    strict = ConfigDict(extra="forbid")
    fields = {k: (_field(v) | None, None) for k, v in case.defaults.items()}
    table = create_model(f"Parameters_{case.name.replace('-', '_')}", __config__=strict, **fields)
    whole = create_model("ParameterFile", __config__=strict, case=(str, ...), parameters=(table | None, None),
                         quick=(table | None, None))
    return whole, table


def _dump(case, params: Mapping[str, Any], quick: Mapping[str, Any] | None = None) -> str:
    import tomli_w

    data = {"case": case.name, "parameters": dict(params)}
    if quick:
        data["quick"] = dict(quick)
    return tomli_w.dumps(data)


def parameter_text(case) -> str:
    """The parameter file of a Python-built shipped case: every default, and what ``--quick``
    changes, under comments that say what the case is and how to run the file."""
    import tomli_w

    header = [f"# finray parameter file: {case.name}",
              f"# {case.description}",
              "# Edit the values, then: finray run THIS_FILE.toml (with --quick the [quick] values",
              "# replace theirs; --set key=value overrides a value). Nothing here is evaluated as code.", ""]
    lines = [tomli_w.dumps({"case": case.name}).strip(), "", "[parameters]"]
    notes = getattr(case, "notes", None) or {}
    for k, v in case.defaults.items():
        line = tomli_w.dumps({k: v}).strip()
        lines.append(f"{line:<24}  # {notes[k]}" if k in notes else line)
    if case.quick:
        lines += ["", "[quick]"] + [tomli_w.dumps({k: v}).strip() for k, v in case.quick.items()]
    return "\n".join(header + lines) + "\n"


def load_parameters(raw: Mapping, label: str, quick: bool = False,
                    overrides: Mapping[str, Any] | None = None) -> tuple[Any, dict]:
    """``(case, overrides)`` of a parsed parameter file: the shipped case it names and the
    parameters to run it with (the file's ``[parameters]``, then with ``quick`` its ``[quick]``,
    then ``overrides``: ``--set``). Every error names the key, the value and what was expected."""
    from finray.casefile.messages import closest, format_errors
    from finray.cases import get_case, list_cases

    name = raw.get("case")
    python_cases = {c.name: c for c in list_cases() if c.case_file is None}
    if not isinstance(name, str) or name not in python_cases:
        files = sorted(c.name for c in list_cases() if c.case_file is not None)
        if isinstance(name, str) and name in files:
            raise CaseError(f"{label}: case = {name!r} has a case file of its own: finray new {name} copies it out")
        hint = closest(name, python_cases) if isinstance(name, str) else None
        raise CaseError(f"{label}: case = {name!r}: expected one of {', '.join(sorted(python_cases))}"
                        + (f"; did you mean {hint!r}?" if hint else ""))
    case = get_case(name)
    whole, table = _models(case)
    try:
        whole.model_validate(dict(raw))
    except ValidationError as exc:
        raise CaseError(f"{label}: " + "; ".join(format_errors(exc, dict(raw), whole))) from None
    params = dict(raw.get("parameters") or {})
    if quick:
        params.update(raw.get("quick") or {})
    if overrides:
        try:
            table.model_validate(dict(overrides))
        except ValidationError as exc:
            raise CaseError("--set: " + "; ".join(format_errors(exc, dict(overrides), table))) from None
        params.update(overrides)
    return case, params


def write_parameters(out_dir: Path, case, params: Mapping[str, Any], origin: str) -> Path:
    """The run folder's :data:`PARAMETERS_FILE`: the case and its resolved parameters (a file
    that ``finray run`` takes to rerun it), under a line that says where they came from."""
    from finray.io.output import atomic_write_text

    header = [f"# finray parameter file: {case.name}, as it ran (from {origin})",
              f"# rerun it: finray run {PARAMETERS_FILE} --out NEW_FOLDER", ""]
    text = "\n".join(header) + _dump(case, {k: v for k, v in params.items() if k in case.defaults})
    path = Path(out_dir) / PARAMETERS_FILE
    atomic_write_text(path, text)
    return path
