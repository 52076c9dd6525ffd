"""Running a case file: build -> run folder (with the resolved ``case.toml``) -> report.

The run folder holds the case exactly as it ran (``case.toml``: the file with the
``[quick]`` table and the ``--set`` overrides applied, every field explicit) and
``run.json`` names it (``case_file``), so that ``finray resume DIR`` and
``finray plot DIR`` rebuild the set-up from the folder alone. The report is the
one the case names (``report = "three-link"``), else the basic report of the
reference body.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

from finray.casefile.build import build_setup
from finray.casefile.load import dump_case, load_case
from finray.casefile.schema import CaseSpec

__all__ = ["CASE_FILE", "run_case_file", "write_case_file", "report_case_run", "reporter_for", "setup_of_run", "run_options",
           "extend_case_file"]

#: the resolved case file in a run folder
CASE_FILE = "case.toml"


def run_options(spec: CaseSpec, **given) -> dict:
    """Run-driver options from ``[output]``; values given (not None) win."""
    o = spec.output
    opts = {"snapshots": o.snapshots, "period_snapshots": o.period_snapshots, "checkpoint_every": o.checkpoint_every,
            "checkpoint_seconds": o.checkpoint_seconds}
    opts.update({k: v for k, v in given.items() if v is not None})
    return opts


def reporter_for(report: str | None):
    """``out_dir -> summary`` of the case report named ``report`` (None: the basic report)."""
    if report is None:
        from finray.report import basic_report

        return basic_report
    from finray.cases import get_case

    case = get_case(report)
    return case.report


def run_case_file(source: str | Path, out_dir: Path, quick: bool = False, overrides: Mapping[str, Any] | None = None,
                  progress: bool = True, label: str | None = None, **options) -> dict:
    """Run a case file into ``out_dir`` and return its report (``summary.json``).

    ``options``: run-driver options (``snapshots``, ``checkpoint_every``, ...), None: from
    the case's ``[output]``.
    """
    from finray import runner
    from finray.errors import FinrayError

    overrides = dict(overrides or {})
    spec = load_case(source, overrides, quick, label)
    where = label or (f"case file {source}" if "\n" not in str(source) else "case file")
    try:
        setup = build_setup(spec)
    except FinrayError as exc:
        raise type(exc)(f"{where}: {exc}") from None
    reporter_for(spec.report)  # an unknown report name fails before the run
    out = Path(out_dir)
    origin = Path(str(source)).name if "\n" not in str(source) else (label or "text")
    write_case_file(out, spec, origin, quick, overrides, "rebuild or resume this run from it: finray resume DIR")
    meta = {"case_file": CASE_FILE, "source": origin, "quick": bool(quick), "overrides": overrides,
            "report": spec.report, "params": setup.params}
    runner.run_setup(setup, out, progress=progress, metadata=meta, **run_options(spec, **options))
    return reporter_for(spec.report)(out)


def write_case_file(out_dir: Path, spec, origin: str, quick: bool, overrides: Mapping[str, Any] | None,
                    hint: str) -> Path:
    """The run folder's ``case.toml``: ``spec`` with every field explicit, under a header that
    names where it came from (``origin``, ``--quick``, each ``--set``) and ``hint``."""
    how = ["--quick"] if quick else []
    how += [f"--set {k}={v!r}" for k, v in (overrides or {}).items()]
    header = f"finray case file, resolved from {origin}" + (f" with {' '.join(how)}" if how else "") + "\n" + hint
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / CASE_FILE).write_text(dump_case(spec, header), encoding="utf-8")
    return out / CASE_FILE


def extend_case_file(path: Path, periods: float) -> str:
    """The text of the case file ``path`` with ``time.periods = periods`` and its header kept,
    one line added (``finray resume DIR --periods N``). Nothing is written here: the caller
    writes it once the longer run is known to fit the folder's checkpoint."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    spec = load_case(path, {"time.periods": float(periods)}, label=f"case file {path}")
    header = []
    for line in text.splitlines():  # the leading comment lines (write_case_file's header)
        if not line.startswith("#"):
            break
        header.append(line[2:] if line.startswith("# ") else line[1:])
    header.append(f"extended to {float(periods):g} periods by: finray resume DIR --periods {float(periods):g}")
    return dump_case(spec, "\n".join(header))


def setup_of_run(out_dir: Path, meta: dict):
    """The set-up of a run folder made from a case file (its ``case.toml``)."""
    path = Path(out_dir) / meta["case_file"]
    return build_setup(load_case(path, label=f"case file {path}"))


def report_case_run(out_dir: Path, meta: dict) -> dict:
    return reporter_for(meta.get("report"))(Path(out_dir))
