"""Immersed bodies: masks, penalisation, divergence source, forces and their momentum balance."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from finray.fluid import FluidError, Grid, divergence, inflow
from finray.fluid import flow, immersed, validation


def disk_bodies(g, centers, radius, velocities=None):
    X, Y = g.cell_centers()
    chis, vels = [], []
    for k, c in enumerate(centers):
        sdf = jnp.sqrt((X - c[0]) ** 2 + (Y - c[1]) ** 2) - radius
        chis.append(immersed.mask_from_sdf(sdf, g.h))
        vels.append(velocities[k] if velocities is not None else g.zeros_velocity())
    return immersed.make_bodies(g, chis, vels, centers)


def test_mask_from_sdf_values_and_area():
    g = Grid((64, 64), 1.0 / 16, [("periodic",) * 2] * 2, dtype=jnp.float64)
    b = disk_bodies(g, [(2.0, 2.0)], 1.0)
    chi = np.asarray(b.chi[0])
    assert chi.max() == 1.0 and chi.min() == 0.0
    np.testing.assert_allclose(float(immersed.mask_from_sdf(jnp.asarray(0.0), 0.1)), 0.5)
    # the symmetric mollifier conserves area to second order: pi R^2
    np.testing.assert_allclose(chi.sum() * g.h ** 2, np.pi, rtol=2e-3)


def test_surface_distance_inverts_the_mask():
    """``surface_distance`` recovers the signed distance (cells) from the mask on its band, for
    masks moved inward by 0, 0.5 and 1 cells, to 1e-9 in float64; off the band it is clipped to
    the band's edge (to the bisection's 2^-19); its derivative with respect to the mask is the inverse mollifier's."""
    s = jnp.linspace(-2.5, 2.5, 101, dtype=jnp.float64)  # signed distance in cells (h = 1)
    for shift in (0.0, 0.5, 1.0):
        chi = immersed.mask_from_sdf(s, 1.0, shift=shift)
        d = np.asarray(immersed.surface_distance(chi, shift))
        band = np.abs(np.asarray(s) + shift) < 0.999
        assert band.sum() > 30
        np.testing.assert_allclose(d[band], np.asarray(s)[band], atol=1e-9)
        np.testing.assert_allclose(d[~band], np.clip(np.asarray(s)[~band] + shift, -1, 1) - shift,
                                   atol=1e-5)  # the bisection's resolution where H' vanishes
        np.testing.assert_allclose(np.asarray(immersed.lift_offset(chi, "surface", shift)), -d)
        assert np.all(np.asarray(immersed.lift_offset(chi, "band")) == 0)
    c = 0.3
    fd = (immersed.surface_distance(c + 1e-6) - immersed.surface_distance(c - 1e-6)) / 2e-6
    np.testing.assert_allclose(float(jax.grad(immersed.surface_distance)(c)), float(fd), rtol=1e-6)
    with pytest.raises(FluidError, match="unknown lift origin"):
        immersed.lift_offset(chi, "wall")


def test_rigid_velocity_is_discretely_solenoidal():
    g = Grid((16, 12, 10), 0.1, [("periodic",) * 2, ("noslip",) * 2, ("outflow",) * 2], dtype=jnp.float64)
    u = immersed.rigid_velocity(g, (0.8, 0.6, 0.5), (1.0, -2.0, 0.5), omega=(0.3, -1.1, 2.0))
    assert float(jnp.max(jnp.abs(divergence(u, g)))) < 1e-12
    x = g.face_centers(1)
    # v = V + (omega x r)_y = -2 + omega_z r_x - omega_x r_z
    np.testing.assert_allclose(np.asarray(u[1]), -2.0 + 2.0 * (np.asarray(x[0]) - 0.8)
                               - 0.3 * (np.asarray(x[2]) - 0.5), atol=1e-12)


def test_penalty_force_is_the_control_volume_momentum_balance():
    """Periodic box, fixed disk, fluid started at U = 1: the momentum-exchange force equals
    -rho dM/dt of the whole box *exactly* (no boundary fluxes; conservative fluxes and projection
    add no net momentum), and the surface-stress force agrees with it to within the coarse-grid
    penalisation error (methods.md 3.1 vs 3.2)."""
    g = Grid((96, 64), 0.1, [("periodic",) * 2] * 2, dtype=jnp.float64)
    b = disk_bodies(g, [(3.0, 3.2)], 0.5)
    prm = flow.params(g, 0.05, rho=2.0)
    st = flow.initial_state(g, (jnp.ones(g.face_shape(0)), jnp.zeros(g.face_shape(1))))
    dt, n = 0.02, 200
    st, _ = flow.run_chunk(st, dt, g, prm, n, b)        # let the impulsive start pass
    M0 = float(jnp.sum(st.u[0])) * g.h ** 2
    st2, info = flow.run_chunk(st, dt, g, prm, 50, b)
    M1 = float(jnp.sum(st2.u[0])) * g.h ** 2
    F = info.forces
    dMdt = 2.0 * (M1 - M0) / (50 * dt)
    assert np.isfinite(dMdt) and dMdt < 0
    np.testing.assert_allclose(float(jnp.mean(F.penalty[:, 0, 0])), -dMdt, rtol=1e-9)
    surf = float(jnp.mean(F.pressure[:, 0, 0] + F.viscous[:, 0, 0]))
    pen = float(jnp.mean(F.penalty[:, 0, 0]))
    # measured gap at D = 10 cells: 14 % (surface below, exchange above); it closes at first order
    # in h (cylinder in a channel: 0.32 at D/h = 10, 0.16 at D/h = 20, see benchmarks/fluid_step.py)
    assert pen > 0 and abs(surf - pen) < 0.25 * pen, (surf, pen)
    # both parts push downstream; lift ~ 0 by symmetry about y = 3.2 (domain is periodic)
    assert float(jnp.mean(F.pressure[:, 0, 0])) > 0 and float(jnp.mean(F.viscous[:, 0, 0])) > 0


def test_deforming_body_divergence_source_with_compatibility():
    """A deforming disk, u_s,x = 0.3 (x - c)^2 + 0.2 (x - c) (div u_s = 0.6 (x - c) + 0.2 != 0):
    after a step div u equals the corrected source chi (div u_s - c_k), which integrates to zero
    (the constant part of the dilatation is removed) so the body keeps its volume."""
    g = Grid((48, 48), 0.1, [("noslip",) * 2, ("slip", "noslip")], dtype=jnp.float64)
    c = (2.4, 2.4)
    us = immersed.rigid_velocity(g, c, (0.0, 0.0))
    r = g.face_centers(0)[0] - c[0]
    us = (us[0] + 0.3 * r ** 2 + 0.2 * r, us[1])
    b = disk_bodies(g, [c], 0.8, velocities=[us])
    un = immersed.union(b, g)
    src = immersed.divergence_source(b, un, g)
    assert abs(float(jnp.sum(src))) < 1e-12
    assert float(jnp.max(src)) > 0.1  # a real source inside the band
    st, info = flow.run_chunk(flow.initial_state(g), 0.02, g, flow.params(g, 0.01), 1, b)
    np.testing.assert_allclose(np.asarray(divergence(st.u, g)), np.asarray(src), atol=1e-11)
    assert float(info.max_div[0]) < 1e-11


def test_two_bodies_forces_are_separate_and_symmetric():
    """Two equal disks placed symmetrically about the channel axis: equal drag, opposite lift."""
    g = Grid((80, 64), 0.1, [(inflow((1.0, 0.0)), "outflow"), ("slip", "slip")], dtype=jnp.float64)
    b = disk_bodies(g, [(2.5, 2.0), (2.5, 4.4)], 0.4)
    st = flow.initial_state(g, (jnp.ones(g.face_shape(0)), jnp.zeros(g.face_shape(1))))
    st, info = flow.run_chunk(st, 0.03, g, flow.params(g, 0.04), 60, b)
    F = info.forces.pressure[-1] + info.forces.viscous[-1]
    assert F[0, 0] > 0.1
    np.testing.assert_allclose(float(F[0, 0]), float(F[1, 0]), rtol=1e-6)
    np.testing.assert_allclose(float(F[0, 1]), -float(F[1, 1]), atol=1e-6 * float(F[0, 0]))
    P = info.forces.penalty[-1]
    np.testing.assert_allclose(float(P[0, 0]), float(P[1, 0]), rtol=1e-6)
    # moments about each centre are equal and opposite too
    M = info.forces.moment_pressure[-1] + info.forces.moment_viscous[-1]
    np.testing.assert_allclose(float(M[0]), -float(M[1]), atol=1e-6 * float(F[0, 0]))


@pytest.mark.parametrize("config", [flow.StepConfig(), flow.StepConfig(band_time=0.02, pressure_guess=True)],
                         ids=["default", "timed-band"])
def test_gradient_of_drag_wrt_inflow_speed_matches_finite_difference(config):
    def drag(U):
        g = Grid((40, 24), 0.1, [(inflow(jnp.stack([U, 0.0 * U])), "outflow"), ("slip", "slip")],
                 dtype=jnp.float64)
        b = disk_bodies(g, [(1.2, 1.2)], 0.35)
        u0 = (U * jnp.ones(g.face_shape(0)), jnp.zeros(g.face_shape(1)))
        st = flow.FlowState(u0, jnp.zeros(g.shape), jnp.asarray(0.0))
        prm = flow.FlowParams(jnp.asarray(0.05), jnp.zeros(2), jnp.asarray(1.0))
        st, info = flow.run_chunk(st, 0.02, g, prm, 8, b, config)
        return info.forces.pressure[-1, 0, 0] + info.forces.viscous[-1, 0, 0]

    U = 1.0
    grad = float(jax.grad(drag)(jnp.asarray(U)))
    eps = 1e-5
    fd = (float(drag(jnp.asarray(U + eps))) - float(drag(jnp.asarray(U - eps)))) / (2 * eps)
    assert grad > 0
    np.testing.assert_allclose(grad, fd, rtol=1e-5)


def test_moving_body_in_fluid_at_rest_has_internal_momentum_term():
    """A disk impulsively moved at U in a periodic box of still fluid: the momentum-exchange force
    on the body (fluid -> body) opposes the motion once the start-up transient has passed."""
    g = Grid((64, 48), 0.1, [("periodic",) * 2] * 2, dtype=jnp.float64)
    U = 0.5

    def bodies_fn(t):
        c = jnp.stack([2.0 + U * t, 2.4 + 0.0 * t])
        X, Y = g.cell_centers()
        chi = immersed.mask_from_sdf(jnp.sqrt((X - c[0]) ** 2 + (Y - c[1]) ** 2) - 0.5, g.h)
        us = immersed.rigid_velocity(g, (0.0, 0.0), (U, 0.0))
        return immersed.Bodies(chi[None], tuple(v[None] for v in us), c[None])

    st, info = flow.simulate(flow.initial_state(g), g, flow.params(g, 0.05), n_steps=60, dt=0.02,
                             bodies_fn=bodies_fn, chunk=60)
    F = info[0].forces
    drag_pen = float(jnp.mean(F.penalty[-20:, 0, 0]))
    drag_surf = float(jnp.mean(F.pressure[-20:, 0, 0] + F.viscous[-20:, 0, 0]))
    assert drag_pen < 0 and drag_surf < 0
    assert abs(drag_pen - drag_surf) < 0.35 * abs(drag_surf), (drag_pen, drag_surf)


# ---- bad input -----------------------------------------------------------------------------

def _channel():
    return Grid((40, 20), 0.1, [(inflow((1.0, 0.0)), "outflow"), ("slip", "slip")])


def test_body_outside_or_touching_the_domain():
    g = _channel()
    with pytest.raises(FluidError, match="outside the domain"):
        immersed.validate_bodies(g, disk_bodies(g, [(10.0, 1.0)], 0.5))
    with pytest.raises(FluidError, match="y-"):
        immersed.validate_bodies(g, disk_bodies(g, [(2.0, 0.2)], 0.5))


def test_body_may_cross_a_named_symmetry_face_only():
    """A disk centred on the slip face y-: refused as it stands, accepted with that face named a
    symmetry plane; a face that is not a slip wall, or a name that is not a face, is refused."""
    g = _channel()
    half = disk_bodies(g, [(2.0, 0.0)], 0.5)
    with pytest.raises(FluidError, match="y-"):
        immersed.validate_bodies(g, half)
    immersed.validate_bodies(g, half, symmetry=("y-",))
    immersed.validate_bodies(g, half, symmetry=((1, 0),))
    with pytest.raises(FluidError, match="y-"):  # the other face does not excuse this one
        immersed.validate_bodies(g, half, symmetry=("y+",))
    with pytest.raises(FluidError, match="must be a slip wall.*'inflow'"):
        immersed.validate_bodies(g, half, symmetry=("x-",))
    with pytest.raises(FluidError, match="'w-' is not one of x-, x\\+, y-, y\\+"):
        immersed.validate_bodies(g, half, symmetry=("w-",))
    with pytest.raises(FluidError, match="symmetry face x\\+ must be a slip wall"):
        flow.simulate(flow.initial_state(g), g, flow.params(g, 0.01), n_steps=1, bodies=half,
                      symmetry=("y-", "x+"))  # x+ is an outflow face


def test_quarter_sphere_domain_equals_the_full_one():
    """The Re = 100 sphere (D = 6 cells, float64, t = 1) computed in the quarter y, z >= 0 of its
    domain, the slip faces y- and z- as mirror planes, gives the full domain's drag to round-off:
    the slip wall's ghost values are the mirror images of the interior and its pressure is
    Neumann, so the symmetric flow about the whole sphere solves the quarter's problem exactly
    (measured: equal to 5e-16 relative at t = 2)."""
    full = validation.sphere_re100(res=6, t_end=1.0, dtype=jnp.float64)
    quarter = validation.sphere_re100(res=6, t_end=1.0, dtype=jnp.float64, quarter=True)
    assert quarter["cells"] * 4 == full["cells"] and quarter["steps"] == full["steps"]
    for key in ("cd_mean", "cd_pressure", "cd_momentum_exchange"):
        assert abs(quarter[key] - full[key]) < 1e-12 * abs(full[key]), (key, quarter[key], full[key])
    assert 0.5 < full["cd_mean"] < 2.0


def test_concave_body_cut_by_a_symmetry_plane():
    """A dumbbell (two overlapping spheres, D = 8 cells, float64) cut at its waist by the plane z = 0:
    its surface is concave across the plane, so the lifted-surface samples of the cells next to it
    fall below the first cell centres, where the odd rates of strain (D_xz, D_yz) must be
    continued as the slip face's ghost cells continue them
    (:func:`immersed.continue_across_slip_faces`). The half domain z >= 0 then gives the whole
    domain's forces to round-off (with clamped samples the viscous drag differs by 5e-3)."""
    def run(half):
        # the other slip faces 5 cells or more from the body, beyond the reach of its samples
        g = Grid((24, 20, 12 if half else 24), 0.125, [("periodic",) * 2, ("slip",) * 2, ("slip",) * 2],
                 dtype=jnp.float64)
        X, Y, Z = g.cell_centers()
        zc = 0.0 if half else 1.5
        sdf = jnp.minimum(*[jnp.sqrt((X - 1.2) ** 2 + (Y - 1.25) ** 2 + (Z - zc - s) ** 2) - 0.5 for s in (0.3, -0.3)])
        b = immersed.make_bodies(g, [immersed.mask_from_sdf(sdf, g.h)], [g.zeros_velocity()], [(1.2, 1.25, zc)])
        immersed.validate_bodies(g, b, symmetry=("z-",) if half else ())
        u0 = (jnp.ones(g.face_shape(0)), jnp.zeros(g.face_shape(1)), jnp.zeros(g.face_shape(2)))
        return flow.run_chunk(flow.initial_state(g, u0), 0.02, g, flow.params(g, 0.02), 5, b)[1].forces

    whole, half = run(False), run(True)
    for k in ("pressure", "viscous"):
        a, b = np.asarray(getattr(whole, k))[:, 0, :2], 2 * np.asarray(getattr(half, k))[:, 0, :2]
        assert np.max(np.abs(a - b)) < 1e-12 * np.max(np.abs(a)), k
    assert abs(float(np.asarray(whole.viscous)[-1, 0, 0])) > 1e-3  # a drag to compare


def test_body_too_small_for_the_grid():
    g = _channel()
    with pytest.raises(FluidError, match="too coarse|thinner"):
        immersed.validate_bodies(g, disk_bodies(g, [(2.0, 1.0)], 0.07))


def test_simulate_checks_bodies():
    g = _channel()
    with pytest.raises(FluidError, match="outside the domain"):
        flow.simulate(flow.initial_state(g), g, flow.params(g, 0.01), n_steps=1,
                      bodies=disk_bodies(g, [(-3.0, 1.0)], 0.5))


def test_sphere_3d_forces_and_momentum_balance():
    """3D path of the force routines: a sphere (D = 8 cells) in a periodic box with the fluid started
    at U = 1 along x.  Momentum exchange = -dM/dt exactly; by the symmetry of the set-up the side
    forces and all moments vanish.  The surface-stress drag is lower than the exchange drag at this
    resolution (measured 0.59 vs 0.83: the penalised band thickens the body by up to a cell, which
    counts twice in 3D; same 2D set-up: 0.80 vs 0.92 at D/h = 8, 0.76 vs 0.84 at D/h = 16)."""
    g = Grid((32, 24, 24), 0.125, [("periodic",) * 2] * 3, dtype=jnp.float64)
    X, Y, Z = g.cell_centers()
    c = (1.5, 1.5, 1.5)
    chi = immersed.mask_from_sdf(jnp.sqrt((X - c[0]) ** 2 + (Y - c[1]) ** 2 + (Z - c[2]) ** 2) - 0.5, g.h)
    b = immersed.make_bodies(g, [chi], [g.zeros_velocity()], [c])
    prm = flow.params(g, 0.02)
    u0 = (jnp.ones(g.face_shape(0)), jnp.zeros(g.face_shape(1)), jnp.zeros(g.face_shape(2)))
    st, _ = flow.run_chunk(flow.initial_state(g, u0), 0.03, g, prm, 30, b)
    M0 = float(jnp.sum(st.u[0])) * g.h ** 3
    st2, info = flow.run_chunk(st, 0.03, g, prm, 10, b)
    M1 = float(jnp.sum(st2.u[0])) * g.h ** 3
    F = info.forces
    dMdt = (M1 - M0) / (10 * 0.03)
    assert np.isfinite(dMdt) and dMdt < 0
    np.testing.assert_allclose(float(jnp.mean(F.penalty[:, 0, 0])), -dMdt, rtol=1e-9)
    surf = np.asarray(jnp.mean(F.pressure + F.viscous, axis=0))[0]
    pen = float(jnp.mean(F.penalty[:, 0, 0]))
    assert 0.4 * pen < surf[0] < pen, (surf, pen)
    assert np.all(np.abs(surf[1:]) < 1e-9 * pen)
    for m in (F.moment_pressure, F.moment_viscous, F.moment_penalty):
        assert m.shape == (10, 1, 3)
        assert float(jnp.max(jnp.abs(m))) < 1e-9 * pen


def test_accelerating_cylinder_added_mass():
    """A disk (R = 0.5, D = 16 cells) accelerating from rest at a = 1 in fluid at rest, in a square
    box of side 8 D with slip walls.  At early times the force is the potential-flow added-mass force
    F = -rho pi R^2 a k (added mass of a circle, e.g. Newman 1977, Marine Hydrodynamics, sec. 4.13;
    k = (b^2 + R^2)/(b^2 - R^2) = 1.025 for a confining circle of equal area, b = 9 R; Brennen 1982).
    Measured at t = 0.05: surface-stress force 1.071 pi R^2 a (1.057 at D = 32 cells), momentum
    exchange 1.39 (1.21 at D = 32 cells).  Both are high at first order because the penalised body
    acts thicker than its mask's 1/2 level; the fluid-side (lifted) pressure of surface_forces sees
    that thickness (the former band pressure gave 1.028 / 1.026, the kink of the pressure across
    the band cancelling the thickness).  Tolerance: within 10 % of 1.025, and below the exchange."""
    L, R, a, res = 8.0, 0.5, 1.0, 16
    g = Grid((int(L * res),) * 2, 1.0 / res, [("slip", "slip")] * 2, dtype=jnp.float64)
    X, Y = g.cell_centers()

    def bodies_fn(t):
        xc = L / 2 - 0.1 + 0.5 * a * t ** 2
        chi = immersed.mask_from_sdf(jnp.sqrt((X - xc) ** 2 + (Y - L / 2) ** 2) - R, g.h)
        us = immersed.rigid_velocity(g, (0.0, 0.0), (a * t, 0.0))
        return immersed.Bodies(chi[None], tuple(v[None] for v in us), jnp.stack([xc, L / 2 + 0 * t])[None])

    st, info = flow.simulate(flow.initial_state(g), g, flow.params(g, 1e-3), n_steps=10, dt=0.005,
                             bodies_fn=bodies_fn, chunk=10)
    F = info[0].forces
    ma = np.pi * R ** 2 * a
    surf = -float(F.pressure[-1, 0, 0] + F.viscous[-1, 0, 0]) / ma
    pen = -float(F.penalty[-1, 0, 0]) / ma
    assert 1.0 < surf < 1.1, surf
    assert surf < pen < 1.5 * surf, (surf, pen)
    assert abs(float(F.pressure[-1, 0, 1])) < 1e-6 * ma  # symmetric about the axis of motion


def test_moving_frame_with_body_is_exactly_galilean():
    """A cylinder towed at -U through fluid at rest, computed on a grid that follows it (frame
    velocity -U, lab-frame velocities stored, inflow face with lab velocity 0), must reproduce the
    fixed cylinder in a uniform stream U to round-off: same forces, u_lab = u_fixed - U
    (methods.md 4.4; the flux, limiter and boundary treatments are shift-invariant)."""
    U = 1.0
    bcs_fixed = [(inflow((U, 0.0)), "outflow"), ("slip", "slip")]
    bcs_tow = [(inflow((0.0, 0.0)), "outflow"), ("slip", "slip")]
    res = []
    for bcs, frame, u_body, u_init in ((bcs_fixed, 0.0, 0.0, U), (bcs_tow, -U, -U, 0.0)):
        g = Grid((64, 32), 0.1, bcs, dtype=jnp.float64)
        b = disk_bodies(g, [(2.0, 1.6)], 0.4,
                        velocities=[immersed.rigid_velocity(g, (2.0, 1.6), (u_body, 0.0))])
        st = flow.initial_state(g, (u_init * jnp.ones(g.face_shape(0)), jnp.zeros(g.face_shape(1))))
        prm = flow.params(g, 0.02, frame_velocity=(frame, 0.0))
        res.append(flow.run_chunk(st, 0.02, g, prm, 40, b))
    (s0, i0), (s1, i1) = res
    np.testing.assert_allclose(np.asarray(s1.u[0]), np.asarray(s0.u[0]) - U, atol=1e-10)
    np.testing.assert_allclose(np.asarray(s1.u[1]), np.asarray(s0.u[1]), atol=1e-10)
    for name in ("pressure", "viscous", "penalty"):
        a, c = np.asarray(getattr(i0.forces, name)), np.asarray(getattr(i1.forces, name))
        np.testing.assert_allclose(c, a, atol=1e-9 * np.abs(a).max())
    assert float(i0.forces.pressure[-1, 0, 0]) > 0.1


def _steady_cylinder(cfl, config, res=8, re=20.0, t_end=6.0):
    """Cylinder D = 1 at Re = 20 in an 8 D x 6 D channel (slip walls), D/8: surface-stress drag,
    momentum-exchange drag (means of the last 20 steps) and the largest velocity on a solid face."""
    g = Grid((8 * res, 6 * res), 1.0 / res, [(inflow((1.0, 0.0)), "outflow"), ("slip", "slip")],
             dtype=jnp.float32)
    b = disk_bodies(g, [(2.4, 3.0)], 0.5)
    st = flow.initial_state(g, (jnp.ones(g.face_shape(0)), jnp.zeros(g.face_shape(1))))
    st, hist = flow.simulate(st, g, flow.params(g, 1.0 / re), t_end=t_end, cfl=cfl, chunk=100, bodies=b,
                             config=config)
    F = hist[-1].forces
    un = immersed.union(b, g)
    solid = max(float(jnp.max(jnp.abs(jnp.where(c >= 1, u, 0.0)))) for c, u in zip(un.chi_face, st.u))
    return (2 * float(np.mean(np.asarray(F.pressure + F.viscous)[-20:, 0, 0])),
            2 * float(np.mean(np.asarray(F.penalty)[-20:, 0, 0])), solid)


def test_a_timed_band_and_the_pressure_guess_make_the_steady_drag_independent_of_dt():
    """Each stage imposing the solid fraction (alpha = chi) relaxes the band's slip at the rate
    1/dt, and the projection after the penalisation leaves -dt grad p on the solid faces: the
    steady flow depends on dt (at D/8 the drag by more than 1% when dt is halved; 0.8% at
    D/16, Re 40, docs/fluid.md). With a fixed band_time and the pressure guess it changes by
    less than 0.2% (measured: 0.08%), and the solid faces' velocity is ten times smaller."""
    default = [_steady_cylinder(c, flow.StepConfig()) for c in (0.4, 0.2)]
    timed = [_steady_cylinder(c, flow.StepConfig(band_time=0.025, pressure_guess=True)) for c in (0.4, 0.2)]
    for route in (0, 1):  # surface stress, momentum exchange
        assert abs(default[1][route] / default[0][route] - 1) > 0.01, default
        assert abs(timed[1][route] / timed[0][route] - 1) < 0.002, timed
    assert timed[0][2] < 0.1 * default[0][2], (timed, default)
    # the same flow: the drags of the two schemes within 2% of each other
    np.testing.assert_allclose(timed[0][0], default[0][0], rtol=0.02)


def test_band_time_is_checked():
    with pytest.raises(FluidError, match="band_time must be a positive time"):
        flow.StepConfig(band_time=0.0)
    with pytest.raises(FluidError, match="band_time applies to lam = inf only"):
        flow.StepConfig(band_time=0.01, lam=100.0)
