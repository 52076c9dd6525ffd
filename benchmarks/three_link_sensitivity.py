"""How the three-link swimmer's rotation range depends on what the paper leaves open.

Paper Fig. 5a gives the reference body's rotation alpha from about -0.8 to +0.2 rad; finray's
runs give about -0.68 to +0.20 over the first period, at every grid tried (docs/coupling.md).
The body density is not stated (neutral buoyancy is assumed), the link thickness and the gap
follow cases.md (aspect ratio 10, tip-to-tip gap 0.2a). This script differentiates the first
period's alpha_min and alpha_max through the coupled run (reverse mode, ``jax.jacrev``) with
respect to the density ratio, the gap, the link width and the Reynolds number, checks one
derivative against a central difference, and prints, for each parameter alone, the change a
linear extrapolation would need to bring alpha_min to -0.8. It is a linearisation at the
case's values, not a search: it says which unstated parameter could plausibly move alpha.

Set-up: ``three-link --quick`` (10a x 8a, a/24, one period at T/500), in float64.
Run: ``python benchmarks/three_link_sensitivity.py [--cells-per-a 24] [--periods 1]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from _derivatives import central_difference, header, value_and_jacobian  # noqa: E402
from finray import coupling  # noqa: E402
from finray.bodies import geometry as geo  # noqa: E402
from finray.bodies import window as win  # noqa: E402
from finray.casefile import build_setup, load_case, shipped_case_text  # noqa: E402
from finray.fluid import flow  # noqa: E402
from finray.mbd.spatial import spatial_inertia  # noqa: E402

NAMES = ("density ratio", "gap / a", "width / a", "Re")


def alpha_extremes(cells_per_a: int, periods: float):
    """``f(params) -> (alpha_min, alpha_max)`` over the run, ``params`` as in ``NAMES``."""
    spec = load_case(shipped_case_text("three-link"), quick=True, label="three-link.toml",
                     overrides={"domain.precision": "float64", "domain.cells_per_length": cells_per_a,
                                "time.periods": periods})
    s = build_setup(spec)
    m0 = s.model
    # the windows are planned for the widest links the derivatives are taken around
    plan = win.plan_windows(s.grid, s.shapes, lift=s.config.lift, names=m0.names)
    h0 = float(m0.parent_pose[1, 0, 2])  # -0.6: centre to hinge, 0.5 a + 0.5 gap

    def f(p):
        r, gap, width, re = p[0], p[1], p[2], p[3]
        a, b = 0.5, 0.5 * width
        mass = r * math.pi * a * b
        inertia = jnp.stack([spatial_inertia(mass, jnp.zeros(2), mass * (a * a + b * b) / 4.0)] * 3)
        scale = (0.5 + 0.5 * gap) / abs(h0)
        model = dataclasses.replace(
            m0, inertia=inertia, mass=jnp.full(3, mass),
            parent_pose=m0.parent_pose.at[:, 0, 2].multiply(scale),
            child_pose=m0.child_pose.at[:, 0, 2].multiply(scale))
        shapes = tuple(geo.Ellipse(1.0, width) for _ in range(3))
        prm = flow.params(s.grid, nu=1.0 / re)
        cs = coupling.CoupledState(s.state, flow.initial_state(s.grid))  # prescribed hinges: fluid at rest
        _, info = coupling.run_coupled(cs, s.dt, model, shapes, s.grid, prm, s.n_steps, s.config,
                                       density_ratio=jnp.full(3, r), windows=plan, remat=True)
        alpha = info.state.orientation.reshape(-1)
        return jnp.stack([jnp.min(alpha), jnp.max(alpha)])

    return f, s


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cells-per-a", type=int, default=24)
    p.add_argument("--periods", type=float, default=1.0)
    args = p.parse_args(argv)
    f, s = alpha_extremes(args.cells_per_a, args.periods)
    p0 = jnp.asarray([1.0, 0.2, 0.1, 200.0])
    print(header())
    print(f"three-link --quick set-up: {s.grid.shape[0]} x {s.grid.shape[1]} cells (a/{args.cells_per_a}), "
          f"{s.n_steps} steps of T/500, float64; parameters {dict(zip(NAMES, np.asarray(p0).tolist()))}")
    fj, (lo, hi), jac, t_f, t_j = value_and_jacobian(f, p0)
    print(f"alpha over the run: {lo:+.4f} .. {hi:+.4f} rad (paper Fig. 5a: about -0.8 .. +0.2; "
          f"forward {t_f:.0f} s, Jacobian {t_j:.0f} s, both with compilation)")
    fd = central_difference(fj, p0, 0)
    print(f"check: d(alpha_min, alpha_max)/d(density ratio) reverse mode {jac[0, 0]:+.5f}, {jac[1, 0]:+.5f}; "
          f"central difference {fd[0]:+.5f}, {fd[1]:+.5f}")
    print(f"{'parameter':<15}{'value':>9}{'d alpha_min':>13}{'d alpha_max':>13}   alone, alpha_min = -0.8 needs")
    for k, name in enumerate(NAMES):
        dmin, dmax = jac[0, k], jac[1, k]
        need = (-0.8 - lo) / dmin if dmin != 0 else float("inf")
        print(f"{name:<15}{float(p0[k]):>9.3g}{dmin:>+13.4g}{dmax:>+13.4g}   "
              f"{name} = {float(p0[k]) + need:.3g} (change {need:+.3g}; alpha_max then "
              f"{hi + dmax * need:+.2f}, linear)")


if __name__ == "__main__":
    main()
