"""Self-propelled three-link swimmer at two resolutions: stability and mean-speed change.

Runs the ``three-link`` case (paper case 1, Re = 200, density ratio 1) for ``--periods``
periods at a/24 and a/32 on the quick domain (10a x 8a) and prints the rotation range of
the middle body, the mean velocity over the last period and the relative change of the
mean speed between the two resolutions. Aim (issue 4): stable for 15 periods, mean speed
changing by less than 5% between resolutions. Run:
``python benchmarks/self_propelled.py [--periods 15]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time

from finray.cases import get_case


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--periods", type=float, default=15.0)
    p.add_argument("--resolutions", default="24,32")
    a = p.parse_args(argv)
    case = get_case("three-link")
    speeds = {}
    for n in [int(x) for x in a.resolutions.split(",")]:
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as d:
            data = case.run(d, quick=True, overrides={"cells_per_a": n, "periods": a.periods}, progress=False)
        h = data["headline"]
        speeds[n] = (h["mean_u"] ** 2 + h["mean_v"] ** 2) ** 0.5
        print(f"a/{n}: alpha {h['alpha_min']:+.3f}..{h['alpha_max']:+.3f} rad (paper about -0.8..+0.2), "
              f"mean U {h['mean_u']:+.4f}, mean V {h['mean_v']:+.4f} (theta_dot_max a), "
              f"{data['parameters']['periods']:g} periods in {time.perf_counter() - t0:.0f} s")
    ns = sorted(speeds)
    if len(ns) >= 2:
        lo, hi = speeds[ns[0]], speeds[ns[-1]]
        print(f"mean speed change a/{ns[0]} -> a/{ns[-1]}: {abs(hi - lo) / hi * 100:.1f}%")


if __name__ == "__main__":
    main()
