"""The three-link swimmer in a perfect fluid without link interaction: a reference for its rotation.

Each ellipse (semi-axes ``A = a/2`` along its major axis and ``B = a/20``) carries the added
mass of an ellipse alone in potential flow (Lamb, Hydrodynamics, art. 72):
``m_11 = rho pi B^2`` along the major axis, ``m_22 = rho pi A^2`` across it and
``J_a = rho pi (A^2 - B^2)^2 / 8`` in rotation. Adding these to each body's spatial inertia
and integrating the tree in vacuum is Kirchhoff's equations for bodies that do not feel each
other (the model of Kanso, Marsden, Rowley & Melli-Huber 2005, J. Nonlinear Sci. 15, 255):
the spatial-vector Newton-Euler force ``I a + v x* I v`` with an anisotropic ``I`` carries the
Munk moment. Started at rest with zero total momentum, the swimmer's motion is then a function
of its shape alone, with no vortex shedding. It prints the range of the reference body's
rotation ``alpha`` over the first period, the paper's Fig. 5a range (about -0.8 to +0.2 rad,
read by eye), the viscous coupled runs of this project (``three-link --quick``: -0.68 to
+0.20), and the vacuum range (no added mass) for comparison.

Run: ``python benchmarks/three_link_potential.py [--periods 1] [--density 1]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import jax.numpy as jnp
import numpy as np

from finray import swimmers
from finray.mbd import initial_state, simulate, zero_momentum_velocity


def added_mass_model(model, a: float = 1.0, aspect: float = 10.0, rho: float = 1.0):
    """The model with each ellipse's potential-flow added mass in its spatial inertia."""
    A, B = 0.5 * a, 0.5 * a / aspect
    # angular-first spatial inertia about the ellipse centre (the body frame origin), body axes
    added = np.diag([rho * math.pi * (A * A - B * B) ** 2 / 8.0, rho * math.pi * B * B, rho * math.pi * A * A])
    return dataclasses.replace(model, inertia=model.inertia + jnp.asarray(added)[None])


def alpha_range(model, periods: float, steps_per_period: int = 500) -> tuple[float, float]:
    state = initial_state(model)
    state = state._replace(velocity=zero_momentum_velocity(model, state))
    n = int(round(periods * steps_per_period))
    _, recs = simulate(model, state, 2 * math.pi / steps_per_period, n_outputs=n, steps_per_output=1)
    ang = np.asarray(recs.state.orientation).reshape(-1)
    return float(ang.min()), float(ang.max())


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--periods", type=float, default=1.0)
    p.add_argument("--density", type=float, default=1.0, help="body density / fluid density")
    args = p.parse_args(argv)
    vacuum = swimmers.three_link(density=args.density)
    fluid = added_mass_model(vacuum)
    for name, m in (("vacuum (bodies only)", vacuum), ("perfect fluid, added mass of each link", fluid)):
        lo, hi = alpha_range(m, args.periods)
        print(f"{name}: alpha {lo:+.3f} .. {hi:+.3f} rad over {args.periods:g} period(s)")
    print("paper Fig. 5a (Re 200, read by eye): about -0.8 .. +0.2 rad; "
          "finray three-link --quick (Re 200, a/24): -0.68 .. +0.20 rad")


if __name__ == "__main__":
    main()
