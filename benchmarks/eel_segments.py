"""Carling's eel as a chain of N rigid segments: does the speed depend on the number of links?

The shipped ``carling-eel`` has the paper's 8 segments. A continuous body (Carling et al.
1998) is the limit of many short links. This writes the shipped case file again with
``--segments`` links of equal length (widths from eq. 18 at their ends, hinge laws of eqs.
19-21 at their joints, the rest of the file unchanged) and runs each on the 4 l x 2 l domain
following the eel at ``--resolution`` cells per l (dt = T/300 at 104 cells per l, scaled with
h), printing the mean speed over the last period as a fraction of the wave speed l/T
(Carling et al.: 0.77).

``--shape wedge`` (default) makes the fluid shapes plain trapezoids: the shipped capsules'
round ends (radius w/2) reach past the next joint once a link is shorter than the body is
wide, and the set-up check refuses links that overlap beyond their neighbours.
``--conversion arc_length`` sets the hinge laws' midline conversion (default eq20, as shipped).
``--set KEY=VALUE`` passes a case-file override to every run.

Run: ``python benchmarks/eel_segments.py [--segments 8,16,32] [--resolution 156] [--periods 6]
[--shape wedge] [--conversion eq20] [--set solver.mask_shift=1]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from importlib import resources
from pathlib import Path

import jax

from finray.casefile import parse_overrides
from finray.casefile.run import run_case_file
from finray.swimmers import carling_width

LENGTH = 0.08  # m, the shipped eel's l


def chain_case_file(n: int, shape: str = "wedge", conversion: str = "eq20") -> str:
    """The shipped case file with its 8 bodies replaced by ``n`` links (same gait and fluid)."""
    lines = resources.files("finray.cases").joinpath("carling-eel.toml").read_text().splitlines(keepends=True)
    head = "".join(lines[:lines.index("[[bodies]]\n")])
    rest = "".join(lines[lines.index("[fluid]\n"):])
    ds = LENGTH / n
    bodies = []
    for i in range(n):
        a, b = carling_width(i * ds, LENGTH), carling_width((i + 1) * ds, LENGTH)  # eq. 18
        if shape == "wedge":
            fluid_shape = f'{{ type = "wedge", length = {ds!r}, height_start = {a!r}, height_end = {b!r} }}'
        else:
            fluid_shape = f'{{ type = "tapered_capsule", length = {ds!r}, r0 = {a / 2!r}, r1 = {b / 2!r} }}'
        text = (f'[[bodies]]\nname = "S{i}"\n' + (f'parent = "S{i - 1}"\n' if i else "")
                + f"shape = {fluid_shape}\n"
                + f'mass_shape = {{ type = "wedge", length = {ds!r}, height_start = {a!r}, height_end = {b!r} }}\n'
                + "density_ratio = 1.0\n")
        if i:
            text += (f'hinge = {{ at = [{ds!r}, 0.0], mode = "prescribed", law = {{ type = "midline", s = {i * ds!r}, '
                     f'ds = {ds!r}, length = {LENGTH!r}, period = 1.2, amplitude = 0.125, offset = 0.03125, '
                     f'ramp = 1.2, conversion = "{conversion}" }} }}\n')
        bodies.append(text + "\n")
    return head.replace("8 segments", f"{n} segments") + "".join(bodies) + rest


def _links(text: str) -> list[int]:
    try:
        out = [int(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated whole numbers, got {text!r}") from None
    if min(out) < 2:
        raise argparse.ArgumentTypeError(f"expected at least 2 links, got {min(out)}")
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--segments", type=_links, default=[8, 16, 32], help="comma-separated numbers of links")
    p.add_argument("--resolution", type=int, default=156, help="cells per body length")
    p.add_argument("--periods", type=float, default=6.0)
    p.add_argument("--shape", choices=["wedge", "tapered_capsule"], default="wedge")
    p.add_argument("--conversion", choices=["eq20", "arc_length"], default="eq20")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    a = p.parse_args(argv)
    n_cells = a.resolution
    overrides = {"domain.size": [0.32, 0.16], "domain.reference_at": [0.08, 0.08], "domain.cells_per_length": n_cells,
                 "time.periods": a.periods, "time.steps_per_period": int(round(300 * n_cells / 104)),
                 "output.snapshots": 1, **parse_overrides(a.set)}
    print(f"carling-eel chains, l/{n_cells}, {a.periods:g} periods, shape {a.shape}, conversion {a.conversion}; "
          f"jax {jax.__version__}, {jax.devices()[0].device_kind}, {platform.machine()}, {os.cpu_count()} cores")
    speeds = {}
    for n in a.segments:
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as d:
            h = run_case_file(chain_case_file(n, a.shape, a.conversion), Path(d), overrides=overrides,
                              progress=False, label=f"carling-eel, {n} links")["headline"]
        speeds[n] = h["speed_ratio"]
        print(f"{n} links: {h['speed_ratio']:.4f} of the wave speed over the last period (Carling et al.: 0.77); "
              f"per period {', '.join(f'{v:.3f}' for v in h['speed_ratio_per_period'])}; "
              f"{time.perf_counter() - t0:.0f} s", flush=True)
    ns = sorted(speeds)
    for lo, hi in zip(ns, ns[1:]):
        print(f"{lo} -> {hi} links: {(speeds[hi] - speeds[lo]) / speeds[lo] * 100:+.1f}%")


if __name__ == "__main__":
    main()
