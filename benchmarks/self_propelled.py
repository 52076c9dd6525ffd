"""Self-propelled 2D swimmers at two or more resolutions: stability and mean-speed change.

``--case three-link`` (default): the ``three-link`` case (paper case 1, Re = 200, density
ratio 1, dt = T/500) on a 12a x 10a domain following the swimmer at ``--resolutions`` cells
per a (24, 32);
prints the rotation range of the middle body, the mean velocity over the last period and the
relative change of the mean speed between the coarsest and the finest resolution.

``--case carling-eel``: the ``carling-eel`` case (paper case 2, water, density ratio 1) on a
4 l x 2 l domain following the eel, at ``--resolutions`` cells per body length (dt = T/300 at
104 cells per l, scaled with the resolution so that the Courant number stays the same);
prints the mean speed over the last period as a fraction of the wave speed l/T (Carling et
al. 1998: 0.77) and the change between resolutions.

``--set KEY=VALUE`` passes a case-file override to every run (``solver.mask_shift=1``);
``--conversion arc_length`` sets the eel's seven hinge laws to the ``asin`` conversion
(the chain's joints on the midline; default: eq. 20's ``atan``, as shipped).
Aim (issue 4): stable for 15 periods, mean speed changing by less than 5% between resolutions.
Run: ``python benchmarks/self_propelled.py [--case carling-eel] [--periods 15]
[--resolutions 208,260] [--set solver.mask_shift=1] [--conversion arc_length]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time

import jax

from finray.casefile import parse_overrides
from finray.cases import get_case


def _overrides(case: str, n: int, periods: float, extra: dict) -> tuple[dict, bool]:
    """(overrides, quick) of one run at resolution ``n``."""
    if case == "three-link":
        # a 12a x 10a domain following the swimmer (it drifts out of the quick 10a x 8a box in
        # about 5 periods): still water enters ahead of it (+x), leaves behind; slip sides
        return {"domain.cells_per_length": n, "time.periods": periods, "domain.size": [12.0, 10.0],
                "domain.reference_at": [6.0, 5.0], "domain.follow": [True, True],
                "domain.boundaries": {"x": ["outflow", {"kind": "inflow", "velocity": [0.0, 0.0]}], "y": "slip"},
                **extra}, True
    return {"domain.size": [0.32, 0.16], "domain.reference_at": [0.08, 0.08], "domain.cells_per_length": n,
            "time.periods": periods, "time.steps_per_period": int(round(300 * n / 104)), **extra}, False


def _speed(case: str, h: dict) -> float:
    if case == "three-link":
        return (h["mean_u"] ** 2 + h["mean_v"] ** 2) ** 0.5
    return h["speed_ratio"]


def _line(case: str, n: int, h: dict) -> str:
    if case == "three-link":
        return (f"a/{n}: alpha {h['alpha_min']:+.3f}..{h['alpha_max']:+.3f} rad (paper about -0.8..+0.2), "
                f"mean U {h['mean_u']:+.4f}, mean V {h['mean_v']:+.4f} (theta_dot_max a)")
    return (f"l/{n}: mean speed {h['mean_speed'] * 1e3:.2f} mm/s = {h['speed_ratio']:.3f} of the wave speed "
            f"(Carling et al.: 0.77), energy gap {h.get('energy_gap', float('nan')) * 100:.0f}%")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--case", choices=["three-link", "carling-eel"], default="three-link")
    p.add_argument("--periods", type=float, default=15.0)
    p.add_argument("--resolutions", default=None, help="comma-separated (default 24,32 for three-link, "
                   "156,208 for carling-eel)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--conversion", choices=["eq20", "arc_length"], default=None,
                   help="carling-eel: the hinge laws' midline conversion (default: the case file's, eq20)")
    a = p.parse_args(argv)
    extra = parse_overrides(a.set)
    if a.conversion:
        if a.case != "carling-eel":
            p.error("--conversion applies to --case carling-eel")
        extra["bodies[*].hinge.law.conversion"] = a.conversion
    res = a.resolutions or ("24,32" if a.case == "three-link" else "156,208")
    print(f"{a.case}, {a.periods:g} periods, jax {jax.__version__}, {jax.devices()[0].device_kind}, "
          f"{platform.machine()}, {os.cpu_count()} cores; overrides {extra or 'none'}")
    case = get_case(a.case)
    speeds = {}
    for n in [int(x) for x in res.split(",")]:
        overrides, quick = _overrides(a.case, n, a.periods, extra)
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as d:
            data = case.run(d, quick=quick, overrides=overrides, progress=False)
        h = data["headline"]
        speeds[n] = _speed(a.case, h)
        print(f"{_line(a.case, n, h)}; {a.periods:g} periods in {time.perf_counter() - t0:.0f} s", flush=True)
    ns = sorted(speeds)
    for lo, hi in zip(ns, ns[1:]):
        print(f"mean speed change {lo} -> {hi} cells: {(speeds[hi] - speeds[lo]) / speeds[hi] * 100:+.1f}%")


if __name__ == "__main__":
    main()
