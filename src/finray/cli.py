"""Command line: ``finray run CASE|FILE.toml [--dry-run|--estimate]``, ``finray new NAME``,
``finray cases``, ``finray resume|plot|animate DIR``.

Errors in the input (unknown case, bad parameter, inconsistent model) are printed
as one line without a traceback, and the exit status is 2.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
import threading
from pathlib import Path

from finray.errors import FinrayError

__all__ = ["main"]


def _split_values(text: str) -> list[str]:
    """``v1,v2,[a,b]`` -> ``["v1", "v2", "[a,b]"]``: commas inside brackets or quotes stay."""
    parts, depth, quote, cur = [], 0, None, ""
    for ch in text:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(cur.strip())
            cur = ""
            continue
        cur += ch
    parts.append(cur.strip())
    return parts


def _parse_sweep(item):
    """``--sweep key=v1,v2,...`` -> ``(key, [(text, value), ...])`` (None without --sweep)."""
    from finray.casefile import parse_value

    if item is None:
        return None
    if "=" not in item:
        raise FinrayError(f"--sweep expects key=v1,v2,..., got {item!r}")
    key, text = (x.strip() for x in item.split("=", 1))
    values = [v for v in _split_values(text) if v]
    if not key or not values:
        raise FinrayError(f"--sweep expects key=v1,v2,..., got {item!r}")
    return key, [(v, parse_value(v)) for v in values]


def _cmd_run(args) -> int:
    from finray.casefile import is_case_path, load_case, parse_overrides
    from finray.casefile.run import run_case_file
    from finray.cases import get_case

    overrides = parse_overrides(args.set)
    sweep = _parse_sweep(args.sweep)
    progress = not args.quiet
    params_of = _parameter_file(args.case, args.quick, overrides)
    if params_of is not None:  # a parameter file of a Python-built case: its values are --set values
        case_name, merged, origin = params_of
        if sweep is not None and sweep[0] not in overrides:
            merged.pop(sweep[0], None)  # the swept key's value in the file is what the sweep replaces
        overrides = merged
        args = argparse.Namespace(**{**vars(args), "case": case_name, "origin": origin})
    if is_case_path(args.case):  # a user's case file
        name = load_case(args.case, overrides, args.quick).name  # input errors before anything runs

        def check(ov):
            load_case(args.case, ov, args.quick)

        def run(out, ov):
            return run_case_file(args.case, out, args.quick, ov, progress, checkpoint_every=args.checkpoint_every,
                                 snapshots=args.snapshots)
    else:
        case = get_case(args.case)
        name = case.name
        opts = {k: v for k, v in (("checkpoint_every", args.checkpoint_every), ("snapshots", args.snapshots),
                                  ("origin", getattr(args, "origin", None))) if v is not None}

        def check(ov):
            case.check(args.quick, ov)

        def run(out, ov):
            return case.run(out, quick=args.quick, overrides=ov, progress=progress, **opts)

    out = Path(args.out) if args.out else Path("results") / name
    if args.dry_run or args.estimate:
        if is_case_path(args.case):
            from finray.casefile import load_setup

            def build(ov):
                return load_setup(args.case, ov, args.quick, label=f"case file {args.case}")
        else:
            def build(ov):
                return case.build(args.quick, ov)
        runs = [(None, overrides)]
        if sweep is not None:
            runs = [(f"{sweep[0]} = {text}", {**overrides, sweep[0]: value}) for text, value in sweep[1]]
        elif not is_case_path(args.case) and case.sweep is not None and case.sweep[0] not in overrides:
            runs = [(f"{case.sweep[0]} = {v}", {**overrides, case.sweep[0]: v}) for v in case.sweep[1]]
        fluid = (None if is_case_path(args.case) or case.estimator is None
                 else (lambda ov: case.estimate(args.quick, ov)))
        return _dry_run(name, args.quick, runs, check, build, args.estimate, out, args.force, fluid)
    held, forceable = _previous_run(out)
    if held and not (args.force and forceable):
        raise FinrayError(held)
    if sweep is None:
        check(overrides)  # a bad --set fails before the run is announced or its folder made
        fresh = not out.exists()
        _check_writable(out)
        if progress:
            print(f"finray: running {name}{' (quick)' if args.quick else ''} -> {out}", file=sys.stderr)
        with _removed_if_left_empty(out, fresh):
            data = run(out, overrides)
        print(json.dumps(data["headline"], indent=2))
        if progress:
            files = ", ".join(sorted(p.name for p in out.iterdir() if not p.name.startswith(".")))
            print(f"finray: wrote {out}: {files}", file=sys.stderr)
        return 0
    return _run_sweep(name, out, overrides, sweep, run, progress, check, args.quick)


def _parameter_file(source: str, quick: bool, overrides: dict):
    """``(case name, overrides, origin)`` when ``source`` is a parameter file of a Python-built
    case (:mod:`finray.casefile.params`): the file's parameters (with ``quick`` its ``[quick]``
    ones), then ``overrides`` (``--set``); None for a shipped case name or a case file."""
    from finray.casefile import is_case_path, read_case
    from finray.casefile.params import is_parameter_file, load_parameters

    if not is_case_path(source):
        return None
    raw, label = read_case(source)
    if not is_parameter_file(raw):
        return None
    case, params = load_parameters(raw, label, quick, overrides)
    return case.name, params, f"the parameter file {source}"


def _previous_run(out: Path) -> tuple[str | None, bool]:
    """Why ``finray run`` into ``out`` would replace a run that is there (None: no run there), and
    whether ``--force`` may replace it.

    A fresh run clears its folder's outputs, checkpoint included, so a folder that holds a run
    (``run.json``, or the ``summary.json`` of a run without a checkpoint) or a sweep
    (``sweep.json``, or runs in its ``key=value`` sub-folders) is not run into without
    ``--force``; an unfinished run is pointed to ``finray resume``; a folder that a live run holds
    (its lock) is named as such, and ``--force`` does not take it either."""
    from finray.runner import lock_holder

    if not out.is_dir():
        return None, True
    pid = lock_holder(out)
    if pid is not None:
        return f"{out} is being written by a run in progress (process {pid}): wait for it, or stop it first", False
    return _held_run(out), True


def _held_run(out: Path) -> str | None:
    """The run or sweep that folder ``out`` (not being written) holds, as ``_previous_run`` says it."""
    from finray.cases import SWEEP
    from finray.runner import RUN_JSON

    hint = "give --force to replace it, or --out DIR to run elsewhere"
    if (out / SWEEP).exists() or any((sub / RUN_JSON).exists() for sub in out.iterdir() if sub.is_dir()):
        return (f"{out} holds a sweep (or runs in its sub-folders): continue an unfinished sweep with "
                f"'finray resume {out}', or {hint}")
    path = out / RUN_JSON
    if not path.exists():  # a run without a driver (fluid validation, vacuum) leaves its summary
        if (out / "summary.json").exists():
            return f"{out} holds a finished run (summary.json): {hint}"
        from finray.cases import unfinished_validation_run

        unfinished = unfinished_validation_run(out)
        if unfinished is not None:
            meta = unfinished[1]
            return (f"{out} holds an unfinished run of {meta.get('case')} (checkpoint at t = {meta.get('t', 0):.6g}, "
                    f"{sum(meta.get('chunks') or [])} steps): continue it with 'finray resume {out}', or {hint}")
        return None
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
        status, step, n = meta.get("status"), meta.get("step"), meta.get("n_steps")
    except (OSError, ValueError, AttributeError):
        return f"{out} holds a run whose {RUN_JSON} cannot be read: {hint}"
    if status == "complete":
        return f"{out} holds a finished run ({n} steps): {hint}"
    ckpt = meta.get("checkpoint_step")
    return (f"{out} holds an unfinished run (status {status!r} at step {step}/{n}"
            + (f", last checkpoint at step {ckpt}" if ckpt else "")
            + f"): continue it with 'finray resume {out}', or {hint}")


def _dry_run(name: str, quick: bool, runs, check, build, estimate: bool, out: Path, force: bool,
             fluid=None) -> int:
    """``finray run ... --dry-run``: each run's input checked and its set-up described, nothing
    written or run (``--estimate``: one chunk compiled and timed, :func:`finray.preflight.preflight`;
    a fluid validation flow, which has no coupled set-up, ``fluid(overrides)``: a few chunks of
    it timed). The last line says whether the output folder holds a run that the run would
    refuse to replace."""
    from finray.preflight import describe, preflight

    for label, ov in runs:
        where = f"{name}{' (quick)' if quick else ''}" + (f", {label}" if label else "")
        try:
            check(ov)
            setup = build(ov)
            pf = None if setup is None else preflight(setup, estimate=estimate)
        except FinrayError as exc:
            raise type(exc)(f"{label}: {exc}" if label else str(exc)) from None
        if pf is None:
            if fluid is None:
                print(f"{where}: parameters checked; this case runs its own driver, with no coupled set-up "
                      f"to describe")
            elif not estimate:
                print(f"{where}: parameters checked; a fluid validation flow (--estimate runs a few chunks of "
                      f"it and times them)")
            else:
                print(f"{where}: parameters checked; estimate (nothing written):")
                print("  " + fluid(ov).replace("\n", "\n  "))
            continue
        print(f"{where}: checked as a run checks it before its first step; nothing run or written")
        print("  " + describe(pf).replace("\n", "\n  "))
    held, forceable = _previous_run(out)
    if held:
        print(f"output: {out} holds a run, which --force would replace" if force and forceable else f"output: {held}")
    return 0


def _check_writable(out: Path) -> None:
    """Fail before anything is compiled or run when the output folder cannot be written."""
    probe = out / ".finray-write-test"
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise FinrayError(f"cannot write into the output folder {out}: {exc.strerror or exc}") from None


@contextlib.contextmanager
def _removed_if_left_empty(out: Path, fresh: bool):
    """Remove the output folder this run made (``fresh``) if the run fails before it writes
    anything into it (e.g. a solver that refuses its set-up), so that no empty folder is left."""
    from finray.casefile.params import PARAMETERS_FILE

    try:
        yield
    except BaseException:
        if fresh:
            with contextlib.suppress(OSError):
                (out / PARAMETERS_FILE).unlink(missing_ok=True)  # written before the run started
                out.rmdir()  # only an empty folder
        raise


def _run_sweep(name, out: Path, overrides: dict, sweep, run, progress: bool, check, quick: bool = False) -> int:
    """One run per value into ``OUT/key=value/``; ``OUT/sweep.json`` collects the headlines.

    ``check(overrides)`` validates each value's input first, so that a bad value stops the sweep
    before any run starts."""
    from finray.cases import sweep_folder
    from finray.io.output import write_json

    key, values = sweep
    if key in overrides:
        raise FinrayError(f"--sweep {key}: the same key is also given with --set")
    folders = [sweep_folder(key, text) for text, _ in values]
    if len(set(folders)) != len(folders):
        raise FinrayError(f"--sweep {key}: repeated values {[t for t, _ in values]}")
    for text, value in values:
        try:
            check({**overrides, key: value})
        except FinrayError as exc:
            raise FinrayError(f"--sweep {key}={text}: {exc}") from None
    _check_writable(out)  # makes the folder
    record = {"case": name, "key": key, "values": [v for _, v in values], "folders": folders, "quick": bool(quick),
              "overrides": overrides, "runs": []}
    for (text, value), folder in zip(values, folders):
        sub = out / folder
        if progress:
            print(f"finray: sweep {key} = {text} -> {sub}", file=sys.stderr)
        data = run(sub, {**overrides, key: value})
        record["runs"].append({"value": value, "folder": folder, "headline": data["headline"]})
        write_json(out / "sweep.json", record)
    print(json.dumps(record["runs"], indent=2))
    if progress:
        print(f"finray: wrote {out / 'sweep.json'} ({len(folders)} runs)", file=sys.stderr)
    return 0


def _cmd_new(args) -> int:
    from finray.casefile import shipped_case_text, shipped_cases
    from finray.casefile.params import parameter_text
    from finray.cases import list_cases

    python_cases = {c.name: c for c in list_cases() if c.case_file is None}
    if args.name in python_cases and args.name not in shipped_cases():
        text = parameter_text(python_cases[args.name])  # a case built in Python: its parameters
    elif args.name in shipped_cases():
        text = shipped_case_text(args.name)
    else:
        from finray.casefile.messages import closest

        hint = closest(args.name, [*shipped_cases(), *python_cases])
        raise FinrayError(f"no shipped case {args.name!r}" + (f" (did you mean {hint!r}?)" if hint else "")
                          + f"; case files: {', '.join(sorted(shipped_cases()))}; parameter files: "
                          + ", ".join(sorted(python_cases)))
    path = Path(args.path) if args.path else Path(f"{args.name}.toml")
    if path.is_dir():
        path = path / f"{args.name}.toml"
    if path.exists() and not args.force:
        raise FinrayError(f"{path} exists; use --force to overwrite it")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    print(f"finray: wrote {path}; edit it, then: finray run {path}", file=sys.stderr)
    return 0


def _cmd_resume(args) -> int:
    from finray.cases import resume_run

    data = resume_run(Path(args.dir), progress=not args.quiet, periods=args.periods)
    print(json.dumps(data["headline"], indent=2))
    return 0


def _cmd_plot(args) -> int:
    from finray.cases import report_run

    data = report_run(Path(args.dir))
    print(json.dumps(data["headline"], indent=2))
    written = data.get("written", ["summary.json", *data["plots"]])
    print(f"finray: wrote in {args.dir}: {', '.join(written) or 'nothing (no finished run)'}", file=sys.stderr)
    return 0


def _cmd_animate(args) -> int:
    from finray.io.plots import animate_vorticity
    from finray.io.vtk import read_pvd, read_vti, unfold_mirrors
    from finray.runner import PVD, read_run

    if args.fps < 1:
        raise FinrayError(f"--fps must be a whole number of frames per second, at least 1, got {args.fps}")
    if args.vmax is not None and not args.vmax > 0:
        raise FinrayError(f"--vmax must be positive (the colour range), got {args.vmax}")
    if not 0.0 < args.fraction <= 1.0:
        raise FinrayError(f"--fraction is the Q level's share of the largest Q, in (0, 1], got {args.fraction}")
    if args.level is not None and not args.level > 0:
        raise FinrayError(f"--level must be a positive Q (Q > 0 marks the vortex cores), got {args.level}")
    if (args.level is not None or args.fraction != 0.05) and not args.topology:
        raise FinrayError("--level and --fraction set the Q level of --topology; add --topology")
    if args.out and Path(args.out).suffix.lower() != ".gif":
        raise FinrayError(f"--out {args.out}: the animation is a GIF; give a file name ending in .gif")
    pvd = Path(args.dir) / PVD
    if not pvd.exists():
        raise FinrayError(f"{args.dir} has no field snapshots ({PVD}); run with --snapshots N")
    listed = [(t, p) for t, p in read_pvd(pvd) if p.exists()]
    if not listed:
        raise FinrayError(f"{pvd} lists no existing snapshot")
    name = "vortex_topology.gif" if args.topology else "vorticity.gif"
    out = Path(args.out) if args.out else Path(args.dir) / name
    try:  # a run computed on one side of symmetry planes is shown whole
        meta = read_run(Path(args.dir))
        symmetry = (meta.get("grid") or {}).get("symmetry") or []
        si = meta.get("units") == "SI"
        unit = "m" if si else "a"  # the coupled cases' own unit: the link length a
        time_unit, period = ("s" if si else "time unit"), meta.get("period")
    except (FinrayError, OSError, ValueError):  # no run.json: a fluid validation run (whole-domain snapshots)
        symmetry, unit, time_unit, period = [], "D", "D/U", None
    if args.last_period:
        if not period:
            raise FinrayError(f"--last-period: {args.dir} has no period (run.json)")
        end = listed[-1][0]
        listed = [(t, p) for t, p in listed if t > end - period * (1.0 - 1e-9)]  # (end - T, end]: a loop
    files = [p for _, p in listed]
    read = (lambda p: unfold_mirrors(read_vti(p), symmetry)) if symmetry else read_vti
    frames = [lambda p=p: read(p) for p in files]

    def progress(stage: str, k: int, n: int) -> None:  # one \r line on stderr, cleared at the end
        sys.stderr.write(f"\r  {stage} snapshot {k}/{n}" + ("\r" + " " * 40 + "\r" if k == n else ""))
        sys.stderr.flush()

    shown = None if args.quiet else progress
    if args.topology:
        from finray.io.topology import animate_vortex_topology

        if len(read(files[0]).shape) != 3:
            raise FinrayError(f"--topology draws the Q isosurfaces of 3D snapshots; {args.dir} has 2D ones")
        _, q0 = animate_vortex_topology(out, frames, fps=args.fps, period=period, level=args.level,
                                        fraction=args.fraction, vmax=args.vmax, length_unit=unit,
                                        time_unit=time_unit, progress=shown)
        level = "no vortex core in the fluid" if q0 is None else f"Q = {q0:.3g} 1/{time_unit}^2"
        print(f"finray: wrote {out} ({len(files)} frames, {level})", file=sys.stderr)
        return 0
    animate_vorticity(out, frames, fps=args.fps, vmax=5.0 if args.vmax is None else args.vmax, length_unit=unit,
                      progress=shown)
    print(f"finray: wrote {out} ({len(files)} frames)", file=sys.stderr)
    return 0


def _cmd_cases(args) -> int:
    from finray.cases import list_cases

    cases = list_cases()
    width = max(len(c.name) for c in cases)
    for c in cases:
        print(f"{c.name:<{width}}  {'[toml]' if c.case_file else '      '}  {c.description}")
    print("[toml]: a shipped case file; the others take a parameter file. 'finray new NAME' writes either, "
          "'finray run FILE.toml' runs it",
          file=sys.stderr)
    return 0


def build_parser() -> argparse.ArgumentParser:
    import finray

    p = argparse.ArgumentParser(prog="finray", description="Self-propelled biomimetic swimmers.")
    p.add_argument("--version", action="version", version=f"finray {finray.__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a shipped case or a case file")
    r.add_argument("case", help="case name (see 'finray cases') or a case file FILE.toml")
    r.add_argument("--quick", action="store_true", help="coarse, short version of the case")
    r.add_argument("--out", help="output folder (default results/CASE)")
    r.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a case parameter, or a case-file field by its dotted key (domain.cells_per_length=48)")
    r.add_argument("--sweep", metavar="KEY=V1,V2,...", help="one run per value into OUT/KEY=VALUE/, and OUT/sweep.json")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.add_argument("--snapshots", type=int, metavar="N",
                   help="save the fields at N evenly spaced times (default: the end)")
    r.add_argument("--checkpoint-every", type=int, metavar="CHUNKS", help="chunks between checkpoints (default 10)")
    r.add_argument("--force", action="store_true",
                   help="run into an output folder that holds a run or a sweep, replacing it (checkpoint included)")
    r.add_argument("--dry-run", action="store_true",
                   help="check the input and the swimmer on the grid as the run does before its first step, print "
                        "the grid, bodies, time steps and windows; run and write nothing")
    r.add_argument("--estimate", action="store_true",
                   help="--dry-run, and compile and time a few coupled steps: seconds per step, memory of a "
                        "compiled chunk, the run's expected wall time on this machine")
    r.set_defaults(func=_cmd_run)
    rs = sub.add_parser("resume", help="continue an interrupted run from its last checkpoint, then report")
    rs.add_argument("dir", help="the run folder")
    rs.add_argument("--periods", type=float, metavar="N",
                    help="run to N periods in all, also a finished run (it continues from its final checkpoint)")
    rs.add_argument("--quiet", action="store_true", help="no progress output")
    rs.set_defaults(func=_cmd_resume)
    pl = sub.add_parser("plot", help="re-make summary.json and the plots of a finished or running run folder")
    pl.add_argument("dir", help="the run folder")
    pl.set_defaults(func=_cmd_plot)
    an = sub.add_parser("animate", help="a vorticity GIF from a run folder's field snapshots")
    an.add_argument("dir", help="the run folder")
    an.add_argument("--out", help="GIF file (default DIR/vorticity.gif, with --topology DIR/vortex_topology.gif)")
    an.add_argument("--fps", type=int, default=8, help="frames per second (default 8)")
    an.add_argument("--vmax", type=float,
                    help="colour range: vorticity +-VMAX (default 5); with --topology |vorticity| 0..VMAX "
                         "on the surfaces (default: from the frame with the largest Q)")
    an.add_argument("--topology", action="store_true",
                    help="3D runs: the Q isosurfaces seen along y and along z, one level for all frames")
    an.add_argument("--fraction", type=float, default=0.05,
                    help="with --topology: the level as a share of the largest Q in the fluid over all frames "
                         "(default 0.05)")
    an.add_argument("--level", type=float, help="with --topology: the level Q itself (overrides --fraction)")
    an.add_argument("--quiet", action="store_true", help="no progress output")
    an.add_argument("--last-period", action="store_true",
                    help="only the snapshots of the last gait period (output.period_snapshots asks for them)")
    an.set_defaults(func=_cmd_animate)
    nw = sub.add_parser("new", help="write a shipped case's TOML file to edit and run")
    nw.add_argument("name", help="shipped case with a case file (see 'finray cases')")
    nw.add_argument("path", nargs="?", help="file or folder to write (default ./NAME.toml)")
    nw.add_argument("--force", action="store_true", help="overwrite an existing file")
    nw.set_defaults(func=_cmd_new)
    c = sub.add_parser("cases", help="list the shipped cases")
    c.set_defaults(func=_cmd_cases)
    return p


class _Terminated(KeyboardInterrupt):
    """SIGTERM outside a run that handles it (a run without checkpoints, a plot)."""


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """SIGTERM stops the command the way Ctrl-C does, with a message, instead of ending the
    process silently; a checkpointing run installs its own handler while it runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise _Terminated

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from finray.errors import RunInterrupted

    try:
        with _sigterm_as_interrupt():
            return args.func(args)
    except RunInterrupted as exc:
        print(f"finray: {exc}", file=sys.stderr)
        return 128 + (exc.signum or 2)
    except FinrayError as exc:
        print(f"finray: error: {exc}", file=sys.stderr)
        return 2
    except _Terminated:
        print("\nfinray: stopped by SIGTERM", file=sys.stderr)
        return 128 + signal.SIGTERM
    except KeyboardInterrupt:
        print("finray: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # a file that cannot be read or written (missing, no permission, disk full)
        where = f": {exc.filename}" if exc.filename else ""
        print(f"finray: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
