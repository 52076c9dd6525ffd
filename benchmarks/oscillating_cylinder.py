"""Cylinder oscillating in fluid at rest: added mass and damping against Stokes (1851), by resolution.

Prints C_a and C_v from the coupling's momentum balance (projection) and from the surface-stress
integral at several grid spacings, with the exact values of Stokes' linear solution.
Run: ``python benchmarks/oscillating_cylinder.py [--quick] [--res 24 32 48 64] [--half]``;
``--half`` computes the half of the box on one side of the oscillation's line, a symmetry plane
(the same discrete problem at half the cells).
"""

from __future__ import annotations

import argparse
import platform

import jax

from finray.cases.oscillating_cylinder import oscillating_cylinder


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--res", type=int, nargs="+", help="cells per diameter (default 12 16 24 32)")
    ap.add_argument("--half", action="store_true", help="the half box y >= 0, y = 0 a symmetry plane")
    args = ap.parse_args()
    res = args.res or ((12, 16) if args.quick else (12, 16, 24, 32))
    if any(n < 4 for n in res):
        ap.error(f"--res: cells per diameter must be at least 4, got {res}")
    print(f"# {platform.processor() or platform.machine()}, {jax.devices()[0]}, beta = 10, KC = 0.5, box 12 D"
          + (", half box (symmetry plane y = 0)" if args.half else ""))
    print(f"{'D/h':>5} {'Ca proj':>8} {'Cv proj':>8} {'Ca surf':>8} {'Cv surf':>8} {'Ca ref':>7} {'Cv ref':>7} {'wall s':>7}")
    for n in res:
        r = oscillating_cylinder(cells_per_d=n, box=12.0, periods=3.0, steps_per_period=200, half=args.half)
        print(f"{n:5d} {r['ca_projection']:8.4f} {r['cv_projection']:8.4f} {r['ca_surface']:8.4f} "
              f"{r['cv_surface']:8.4f} {r['ca_stokes']:7.4f} {r['cv_stokes']:7.4f} {r['wall_s']:7.1f}", flush=True)


if __name__ == "__main__":
    main()
