"""Command line: ``finray run CASE``, ``finray cases``.

Errors in the input (unknown case, bad parameter, inconsistent model) are printed
as one line without a traceback, and the exit status is 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from finray.errors import FinrayError

__all__ = ["main"]


def _parse_set(items):
    from finray.cases import parse_value

    out = {}
    for item in items or []:
        if "=" not in item:
            raise FinrayError(f"--set expects key=value, got {item!r}")
        k, v = item.split("=", 1)
        out[k.strip()] = parse_value(v)
    return out


def _cmd_run(args) -> int:
    from finray.cases import get_case

    case = get_case(args.case)
    out = Path(args.out) if args.out else Path("results") / case.name
    overrides = _parse_set(args.set)
    if not args.quiet:
        print(f"finray: running {case.name}{' (quick)' if args.quick else ''} -> {out}", file=sys.stderr)
    data = case.run(out, quick=args.quick, overrides=overrides, progress=not args.quiet)
    print(json.dumps(data["headline"], indent=2))
    if not args.quiet:
        files = ", ".join(sorted(p.name for p in out.iterdir() if not p.name.startswith(".")))
        print(f"finray: wrote {out}: {files}", file=sys.stderr)
    return 0


def _cmd_cases(args) -> int:
    from finray.cases import list_cases

    cases = list_cases()
    width = max(len(c.name) for c in cases)
    for c in cases:
        print(f"{c.name:<{width}}  {c.description}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    import finray

    p = argparse.ArgumentParser(prog="finray", description="Self-propelled biomimetic swimmers.")
    p.add_argument("--version", action="version", version=f"finray {finray.__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="run a shipped case")
    r.add_argument("case", help="case name (see 'finray cases')")
    r.add_argument("--quick", action="store_true", help="coarse, short version of the case")
    r.add_argument("--out", help="output folder (default results/CASE)")
    r.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a case parameter")
    r.add_argument("--quiet", action="store_true", help="no progress output")
    r.set_defaults(func=_cmd_run)
    c = sub.add_parser("cases", help="list the shipped cases")
    c.set_defaults(func=_cmd_cases)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except FinrayError as exc:
        print(f"finray: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("finray: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
