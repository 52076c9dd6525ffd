"""Coarse-grid validation against published data (full resolution: benchmarks/fluid_step.py).

* Lid-driven cavity, Re = 100: centreline velocities of Ghia, Ghia & Shin (1982), J. Comput. Phys.
  48, 387, Tables I and II (129 x 129 multigrid solution).
* Circular cylinder, Re = 40, steady: drag coefficient 1.50-1.58 and recirculation length
  2.10-2.35 D (Dennis & Chang 1970, J. Fluid Mech. 42, 471; Fornberg 1980, J. Fluid Mech. 98, 819;
  Wu & Shu 2009: 1.565 and 2.31 D), as collected in /work/shared/reference/cases.md.
"""

import jax.numpy as jnp
import numpy as np

from finray.fluid import Grid, inflow, noslip
from finray.fluid import flow, immersed

# Ghia et al. 1982, Re = 100: u(0.5, y) (Table I) and v(x, 0.5) (Table II)
GHIA_Y = [1.0, 0.9766, 0.9688, 0.9609, 0.9531, 0.8516, 0.7344, 0.6172, 0.5, 0.4531, 0.2813, 0.1719,
          0.1016, 0.0703, 0.0625, 0.0547, 0.0]
GHIA_U = [1.0, 0.84123, 0.78871, 0.73722, 0.68717, 0.23151, 0.00332, -0.13641, -0.20581, -0.2109,
          -0.15662, -0.1015, -0.06434, -0.04775, -0.04192, -0.03717, 0.0]
GHIA_X = [1.0, 0.9688, 0.9609, 0.9531, 0.9453, 0.9063, 0.8594, 0.8047, 0.5, 0.2344, 0.2266, 0.1563,
          0.0938, 0.0781, 0.0703, 0.0625, 0.0]
GHIA_V = [0.0, -0.05906, -0.07391, -0.08864, -0.10313, -0.16914, -0.22445, -0.24533, 0.05454,
          0.17527, 0.17507, 0.16077, 0.12317, 0.1089, 0.10091, 0.09233, 0.0]


def cavity_profiles(n, re, t_end, dtype=jnp.float32):
    g = Grid((n, n), 1.0 / n, [("noslip", "noslip"), ("noslip", noslip((1.0, 0.0)))], dtype=dtype)
    st, hist = flow.simulate(flow.initial_state(g), g, flow.params(g, 1.0 / re), t_end=t_end,
                             cfl=0.5, chunk=400)
    u = np.asarray(st.u[0])[n // 2, :]          # x-faces at x = 0.5 (n even)
    v = np.asarray(st.u[1])[:, n // 2]          # y-faces at y = 0.5
    y = np.concatenate([[0.0], g.coords(1), [1.0]])
    x = np.concatenate([[0.0], g.coords(0), [1.0]])
    u_ghia = np.interp(GHIA_Y, y, np.concatenate([[0.0], u, [1.0]]))
    v_ghia = np.interp(GHIA_X, x, np.concatenate([[0.0], v, [0.0]]))
    maxdiv = max(float(np.max(i.max_div)) for i in hist)
    return u_ghia - GHIA_U, v_ghia - GHIA_V, maxdiv


def test_cavity_re100_centrelines_vs_ghia():
    """32 x 32 cells, float32, t = 20 (steady).  Measured max deviation: 0.004 (u), 0.007 (v);
    tolerance 0.02 (2 % of the lid speed)."""
    du, dv, maxdiv = cavity_profiles(32, 100.0, 20.0)
    assert np.max(np.abs(du)) < 0.02, du
    assert np.max(np.abs(dv)) < 0.02, dv
    assert maxdiv <= 1e-5


def cylinder_re40(res, lx=16.0, ly=12.0, t_end=30.0, dtype=jnp.float32):
    """Cylinder D = 1 at (0.3 lx, ly/2), uniform inflow U = 1, convective outflow, slip sides."""
    D, h = 1.0, 1.0 / res
    g = Grid((int(lx * res), int(ly * res)), h, [(inflow((1.0, 0.0)), "outflow"), ("slip", "slip")],
             dtype=dtype)
    xc = (0.3 * lx, 0.5 * ly)
    X, Y = g.cell_centers()
    chi = immersed.mask_from_sdf(jnp.sqrt((X - xc[0]) ** 2 + (Y - xc[1]) ** 2) - D / 2, h)
    b = immersed.make_bodies(g, [chi], [g.zeros_velocity()], [xc])
    st = flow.initial_state(g, (jnp.ones(g.face_shape(0)), jnp.zeros(g.face_shape(1))))
    st, hist = flow.simulate(st, g, flow.params(g, 1.0 / 40.0), t_end=t_end, cfl=0.3, chunk=200,
                             bodies=b)
    F = hist[-1].forces
    k = min(50, F.pressure.shape[0])
    cd = {name: 2.0 * float(np.mean(np.asarray(getattr(F, name))[-k:, 0, 0]))
          for name in ("pressure", "viscous", "penalty")}
    cl = 2.0 * float(np.mean(np.asarray(F.pressure + F.viscous)[-k:, 0, 1]))
    # recirculation length: first zero of u on the axis behind the cylinder
    u = np.asarray(st.u[0])
    j = int(round(xc[1] / h))
    uc = 0.5 * (u[:, j - 1] + u[:, j])
    xf = g.coords(0, staggered=True)
    i0 = np.searchsorted(xf, xc[0] + D / 2)
    i = i0 + int(np.argmax(uc[i0:] > 0))
    xr = xf[i - 1] - uc[i - 1] * (xf[i] - xf[i - 1]) / (uc[i] - uc[i - 1])
    return cd, cl, (xr - xc[0] - D / 2) / D


def test_cylinder_re40_drag_and_wake_coarse():
    """D = 10 cells, 16 D x 12 D (8 % blockage), float32.

    Reference: Cd = 1.50-1.58, L_r = 2.10-2.35 D.  At D/h = 10 the penalised body is first-order
    accurate; measured Cd (surface stress) ~ 1.45, momentum exchange ~ 1.9, L_r ~ 2.6 D.  The stated
    coarse-grid tolerance: surface-stress Cd within 15 % of 1.54, L_r within 30 % of 2.2 D, the two
    force estimates within 35 % of each other; lift ~ 0 by symmetry.  (Full resolution in
    benchmarks/fluid_step.py.)
    """
    cd, cl, lr = cylinder_re40(10)
    total = cd["pressure"] + cd["viscous"]
    assert abs(total - 1.54) < 0.15 * 1.54, cd
    assert cd["pressure"] > cd["viscous"] > 0.2, cd
    assert abs(cd["penalty"] - total) < 0.35 * total, cd
    assert abs(cl) < 1e-3
    assert abs(lr - 2.2) < 0.3 * 2.2, lr
