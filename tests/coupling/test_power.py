"""Outputs of a coupled run (finray.power): wrench sweep, inverse-dynamics torques, powers, energy balance.

References: ``methods.md`` 3.3 (joint torques by the backward wrench sweep, actuator torques
by inverse dynamics as a cross-check of the projection, input power and the energy check
``<P_in> = -<P_h>`` over a periodic gait); the reference paper's eqs. 30-34.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from finray import power, swimmers
from finray.mbd import forward_kinematics, initial_state, simulate
from finray.mbd.integrate import state_derivative
from finray.mbd.kinematics import kinetic_energy
from finray.mbd.motion import Constant, Sinusoid
from finray.mbd.state import State, impose_prescribed

from trees import random_tree


def _random_states(model, rng, k):
    """``k`` random states stacked (nothing imposed: angles and rates as drawn)."""
    n, d = model.n_bodies, model.dim
    if d == 2:
        ori = rng.normal(size=k)
    else:
        ori = rng.normal(size=(k, 4))
        ori /= np.linalg.norm(ori, axis=1, keepdims=True)
    return State(rng.uniform(0, 3, size=k), rng.normal(size=(k, d)), ori, rng.normal(size=(k, model.nv)),
                 rng.normal(size=(k, n)), rng.normal(size=(k, n)))


def _subtree(model, j):
    sub = [j]
    for k in sub:
        sub.extend(model.children(k))
    return sub


def _hand_hinge_torques(model, poses, W):
    """Moment about each hinge axis of the wrenches on the bodies it carries (statics by hand)."""
    d = model.dim
    P = np.asarray(poses)
    tau = np.zeros(model.n_bodies)
    for j in model.order[1:]:
        H = P[model.parent[j]] @ np.asarray(model.parent_pose[j])  # hinge frame in world
        h = H[:d, d]
        for k in _subtree(model, j):
            r = P[k][:d, d] - h
            if d == 2:
                tau[j] += W[k, 0] + r[0] * W[k, 2] - r[1] * W[k, 1]
            else:
                tau[j] += H[:3, 2] @ (W[k, :3] + np.cross(r, W[k, 3:]))
    return tau


@pytest.mark.parametrize("factory", [swimmers.three_link, swimmers.carling_eel, swimmers.pufferfish_tree])
def test_wrench_sweep_is_the_moment_about_each_hinge_axis(factory):
    """Backward sweep (methods.md 3.3) against the moment of the subtree's wrenches about the hinge
    axis, computed from world positions: branches (three-link), a chain of 8 (Carling), 3D (pufferfish)."""
    model = factory()
    rng = np.random.default_rng(7)
    states = _random_states(model, rng, 4)
    W = rng.normal(size=(4, model.n_bodies, model.nv))
    got = power.hinge_hydrodynamic_torques(model, states, W)
    poses = jax.jit(jax.vmap(lambda s: forward_kinematics(model, s).poses))(states)
    for P, w, g in zip(poses, W, got):
        np.testing.assert_allclose(g, _hand_hinge_torques(model, P, w), rtol=1e-12, atol=1e-12)


def _actuated_tree(rng, dim, base=None):
    """Random tree with prescribed and torque-law hinges (both kinds present), no springs,
    dampers or gravity."""
    while True:
        model = random_tree(rng, dim, int(rng.integers(3, 7)), modes=("prescribed", "torque"), gravity=False)
        if {"prescribed", "torque"} <= set(model.hinge_mode):
            break
    model = model.replace(damping=model.damping * 0)
    if base is not None:
        model = model.replace(base_mode=base[0], base_laws=base[1])
    return model


def _energy_rates(model, states, W):
    """Per state (prescribed entries imposed): d KE/dt along the motion (forward-mode derivative of
    KE along the state derivative of hybrid dynamics), actuator torques and base reaction."""
    def one(s, w):
        s = impose_prescribed(model, s)[0]
        deriv, dyn = state_derivative(model, s, w)
        ke = lambda st: kinetic_energy(model, forward_kinematics(model, st))  # noqa: E731
        return s, jax.jvp(ke, (s,), (deriv,))[1], dyn.torque, dyn.base_reaction

    return jax.jit(jax.vmap(one))(states, W)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("towed", [False, True])
def test_input_power_in_vacuum_is_the_rate_of_kinetic_energy(dim, towed):
    """Energy theorem of the tree in vacuum (no fluid, no gravity): d KE/dt = P_in + P_base + P_ext,
    exact (here to round-off) at any state. P_in: actuator torques of prescribed hinges times their
    rates plus torque laws times rates (eq. 34); P_base: the towing base constraint; P_ext: external
    wrenches through power.hydrodynamic_power (the P_h formula). A random tree of 3-6 bodies, 4 states."""
    rng = np.random.default_rng(100 + dim + 10 * towed)
    nv = 3 if dim == 2 else 6
    base = None
    if towed:  # heave prescribed, the rotations fixed, the rest free
        modes = ["free"] * nv
        laws = [Constant(0.0)] * nv
        lin = 1 if dim == 2 else 3
        modes[lin + 1] = "prescribed"
        laws[lin + 1] = Sinusoid(0.3, 2.0, 0.5)
        for i in range(lin):
            modes[i] = "fixed"
        base = (tuple(modes), tuple(laws))
    model = _actuated_tree(rng, dim, base)
    W = rng.normal(size=(4, model.n_bodies, model.nv))
    st, rates, torques, reactions = _energy_rates(model, _random_states(model, rng, 4), jnp.asarray(W))
    p_in, _ = power.input_power(model, st, torques)
    p_base = power.towing_power(model, st, reactions)
    p_ext = power.hydrodynamic_power(model, st, W)
    assert np.all(np.abs(p_in) > 1e-3)
    if towed:
        assert np.all(np.abs(p_base) > 1e-6)
    np.testing.assert_allclose(p_in + p_base + p_ext, rates, rtol=1e-10, atol=1e-10)


def test_inverse_dynamics_from_finite_differences_reproduces_the_recorded_torques():
    """A vacuum run of the three-link swimmer with a constant external wrench: RNEA with central
    differences of the recorded velocities gives the hybrid-dynamics torques to O(dt^2) (dt = T/500:
    measured 2e-5 of the largest torque, asserted 1e-4), and the free base needs no force (measured
    residual 2e-4 of the external wrench, asserted 1e-3)."""
    model = swimmers.three_link()
    W = np.zeros((3, 3))
    W[2] = [0.01, 0.02, -0.03]
    dt = 2 * math.pi / 500
    _, rec = simulate(model, initial_state(model), dt, n_outputs=500, f_ext=jnp.asarray(W))
    st = rec.state
    Ws = np.broadcast_to(W, (501, 3, 3))
    tau, base = power.inverse_dynamics_torques(model, st, Ws, scheme="central")
    ref = np.asarray(rec.torque)
    inner = slice(1, -1)  # numpy.gradient is one-sided at the ends
    scale = np.abs(ref[inner, 1:]).max()
    assert np.abs(tau[inner, 1:] - ref[inner, 1:]).max() < 1e-4 * scale
    assert np.abs(base[inner]).max() < 1e-3 * np.abs(W).max()
    # vacuum energy theorem along the run: the integral of P_in + P_ext is the change of KE
    p = power.input_power(model, st, ref)[0] + power.hydrodynamic_power(model, st, Ws)
    ke = power.body_kinetic_energy(model, st)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * dt)])
    assert np.abs(ke - ke[0] - work).max() < 1e-4 * np.abs(ke - ke[0]).max()


def test_swimming_numbers_on_a_constructed_record():
    """Eqs. 30-33, Strouhal number and speeds on a record built by hand: a reference body moving at
    U = (-0.2, 0) with a tail point sweeping +-0.05 laterally, T = 0.5, fins pushing -x."""
    T, L = 0.5, 0.1
    model = swimmers.three_link(a=L)
    t = np.arange(1, 101) * (T / 50)
    U = np.array([-0.2, 0.0])
    st = State(t, np.stack([U[0] * t, 0.05 * np.sin(2 * np.pi * t / T)], axis=1), np.zeros(100),
               np.zeros((100, 3)), np.zeros((100, 3)), np.zeros((100, 3)))
    st = st._replace(velocity=np.stack([np.zeros(100), U[0] + 0 * t, 0.1 * np.pi / T * np.cos(2 * np.pi * t / T)], 1))
    F = np.zeros((100, 2))
    F[:, 0] = -0.3 + 0.1 * np.sin(4 * np.pi * t / T)  # mean -0.3 along -x: thrust
    p_out = power.output_power(F, U)
    assert np.isclose(p_out[-50:].mean(), 0.3 * 0.2)  # eq. 32: |F_x| |u_x|
    assert np.isclose(power.propulsive_efficiency(0.06, 0.12), 0.5)  # eq. 31
    cf = power.force_coefficients(F, rho=1000.0, speed=0.2, area=2e-3)  # eq. 30
    assert np.isclose(cf[-50:, 0].mean(), -0.3 / (0.5 * 1000 * 0.04 * 2e-3))
    A = power.tail_excursion(model, _select(st, slice(50, 100)), 0, [0.0, 0.0], U)
    assert np.isclose(A, 0.1, rtol=2e-3)  # peak to peak of 0.05 sin, sampled 50 times a period
    assert np.isclose(power.strouhal_number(1 / T, 0.1, 0.2), 1.0)
    vel = power.swimming_velocity(model, st)  # all bodies ride on the reference body: same velocity
    np.testing.assert_allclose(vel[:, 0], U[0])


def _select(st, sl):
    return State(*(np.asarray(x)[sl] for x in st))


# ------------------------------------------------------------------------- the coupled swimmer


def _swimmer(re: float, steps_per_period: int):
    """Three-link swimmer (links of aspect ratio 4: 6 cells thick at a/24, so that the surface
    stresses are resolved) at Reynolds number ``re``, density ratio 1, periodic 6a x 4a box,
    T/``steps_per_period``, 1.5 periods: the last period is analysed after half a period of
    start-up."""
    from finray import coupling
    from finray.bodies import geometry as geo
    from finray.fluid import flow
    from finray.fluid.grid import Grid

    n, aspect = 24, 4.0
    model = swimmers.three_link(aspect=aspect)
    shapes = tuple(geo.Ellipse(1.0, 1.0 / aspect) for _ in range(3))
    grid = Grid((6 * n, 4 * n), 1.0 / n, [("periodic", "periodic")] * 2, origin=(-3.0, -2.0), dtype=jnp.float32)
    prm = flow.params(grid, nu=1 / re)
    T = 2 * math.pi
    from finray.fluid import diagnostics

    # the fluid's energy outside the masks, and the whole field's viscous dissipation
    energy = jax.jit(lambda cs: (power.fluid_energy(model, shapes, grid, cs, prm),
                                 diagnostics.viscous_dissipation(cs.fluid.u, grid, prm.nu)))
    samples, times = [], []

    def record(cs, info):
        samples.append(energy(cs))
        times.append(float(cs.mbd.t))

    _, infos = coupling.simulate_coupled(model, shapes, grid, prm, initial_state(model), T / steps_per_period,
                                         3 * steps_per_period // 2, chunk=steps_per_period // 50, callback=record)
    fe = power.FluidEnergy(*(np.asarray([getattr(s[0], f) for s in samples]) for f in power.FluidEnergy._fields))
    eps_field = np.asarray([s[1] for s in samples])
    return model, shapes, power.stack_infos(infos), fe, np.asarray(times), T, eps_field


@pytest.fixture(scope="module")
def swimmer_run():
    """The swimmer at the paper's Re = 200, T/500."""
    return _swimmer(200.0, 500)


def _scheme_loss(run):
    """How far the input power exceeds the whole field's budget dE_field/dt + 2 mu int D:D
    (bodies and band included, no weighting), as a fraction of it, over the last period; with the
    power summary, the whole field's budget and the power columns it is computed from."""
    model, shapes, info, fe, times, T, eps_field = run
    cols = power.power_columns(model, shapes, info, period=T)
    s = power.power_summary(model, shapes, info, period=T, columns=cols)
    t_end = float(cols["t"][-1])
    whole = power.fluid_power(fe._replace(kinetic=fe.total_kinetic, dissipation=eps_field), times, t_end - T, t_end)
    return 1 - whole["P_fluid"] / s["P_in"], s, whole, cols


def test_energy_balance_of_the_swimmer_over_a_period(swimmer_run):
    """Issue 4 claim: <P_in> = <-P_h> over a period (methods.md 3.3; the bodies' kinetic-energy
    change over the window, 0.05% of P_in here, is accounted for).

    Not met to 2% at this resolution, and the test does not pretend it is. In the penalised
    one-field scheme the actuators' work P_in (the projection's constraint torques, eq. 34) goes to
    the whole momentum field; the fluid outside the masks receives -P_h, less by what the scheme
    dissipates numerically: mostly the penalisation, whose reset of the partly solid faces of the
    smeared interface band to the solid velocity loses energy every stage, plus upwinding and
    the projections. It falls with h: benchmarks/energy_balance.py (2 periods, docs/power.md)
    measures 27.9, 17.5, 15.3, 12.5, 10.7, 9.1 and 8.4% for a/16, 24, 32, 48, 64, 96 and 128
    (observed order 1.2, then 0.5 to 0.6), and 37.0, 26.0, 17.7, 13.6 and 10.6% for the paper's
    aspect ratio 10 at a/24, 32, 48, 64 and 96.

    Asserted: the shortfall is positive (power is lost, never created) and below 30% (measured
    18% here); and the power reaching the fluid, measured twice independently, agrees roughly: the
    surface-stress power -P_h against the fluid's own energy budget dE_fluid/dt + eps (kinetic
    energy and viscous dissipation outside the masks, from the fields every 10 steps) within 25%
    (measured: the budget 21% below -P_h; it was 4% below with the in-band pressure, which
    however under-predicted the added mass of an oscillating cylinder by 25% against Stokes'
    solution, cases/oscillating_cylinder.py). The budget weights the field by 1 - chi while the
    lifted surface lies 2-4 cells out: the two measure the power across different surfaces of the
    smeared band. The whole field's budget dE_field/dt + 2 mu int D:D (bodies and band included)
    lies below P_in by the scheme's own loss, between 20 and 45% here."""
    fe, times, T = swimmer_run[3:6]
    loss, s, whole, cols = _scheme_loss(swimmer_run)
    assert s["P_in"] > 0 and s["P_h"] < 0
    assert abs(s["dKE_body_dt"]) < 0.01 * s["P_in"]
    assert 0.0 < s["energy_balance"] < 0.30, s
    t_end = float(cols["t"][-1])
    fl = power.fluid_power(fe, times, t_end - T, t_end)
    assert abs(fl["P_fluid"] / -s["P_h"] - 1) < 0.25, (fl, s["P_h"])
    # the whole field's budget (bodies included, no weighting) is below P_in by the scheme's own
    # loss, positive (measured 33% here; 6.2% at a/128, falling at first order, docs/power.md)
    assert 0.2 < loss < 0.45, (whole, s["P_in"])
    assert whole["dissipation"] > fl["dissipation"]  # the band's cells add their share
    # the energy-residual column closes the body balance row by row with the same shortfall
    win = power.period_window(cols["t"], T)
    assert np.isclose(-np.mean(cols["energy_residual"][win]) / s["P_in"], s["energy_balance"], atol=0.02)


def test_the_schemes_loss_scales_with_the_cell_over_the_boundary_layer(swimmer_run):
    """The scheme's own loss (the input power less the whole field's budget, mostly the
    penalisation's resets of the smeared band) is a first-order error in h over the boundary
    layer's thickness, which scales as a / sqrt(Re): at the same grid a slower, thicker-layered
    flow loses less. benchmarks/energy_balance.py (2 periods, docs/power.md) measures at a/24
    33.0% at Re 200, 22.4% at Re 50 and 10.8% at Re 12.5 (loss / (h sqrt(Re) / a) = 0.56, 0.76,
    0.73), and at a/64 13.4%, 7.4% and 3.4%; at Re 12.5 the input power itself does not change
    with the grid (0.1835 to 0.1840 from a/24 to a/64) while the budget rises towards it.
    Asserted: the same swimmer at Re 12.5 (T/1500, inside the viscous limit) loses between 0.2
    and 0.5 of what it loses at Re 200 on the same grid (sqrt(12.5 / 200) = 0.25; a loss that
    did not depend on the flow, such as an error of bookkeeping, would give 1; measured 0.109
    against 0.334, 0.33)."""
    loss_200 = _scheme_loss(swimmer_run)[0]
    loss, s, whole, _ = _scheme_loss(_swimmer(12.5, 1500))
    assert 0.0 < loss and 0.2 < loss / loss_200 < 0.5, (loss, loss_200, s["P_in"], whole)


def test_inverse_dynamics_torque_against_the_projection_torque(swimmer_run):
    """methods.md 3.3: the actuator torque from inverse dynamics (surface-stress wrenches as external
    wrenches, backward-difference accelerations) against the projection's constraint torque.
    Same shape and phase (correlation > 0.99; measured 0.997 and 0.999), smaller amplitude: the
    coupled bodies feel the momentum-exchange loads of the penalised band, larger than the
    surface-stress loads (the first-order thickening of a penalised body; see also
    tests/fluid/test_immersed.py, added mass of a disk). Least-squares ratio 0.75 and 0.74 here;
    benchmarks/energy_balance.py (hinges 1 and 2) gives 0.74/0.78, 0.83/0.85, 0.87/0.89, 0.91/0.91
    and 0.94/0.94 at a/16, 24, 32, 48 and 128, rising towards 1: asserted between 0.6 and 0.9.
    The inverse-dynamics force on the free base (should vanish) is 8% of the rms hydrodynamic
    force on the bodies: asserted below 15%."""
    model, shapes, info, fe, times, T, _ = swimmer_run
    W = power.hydrodynamic_wrenches(model, shapes, info.forces).total
    tau_id, base = power.inverse_dynamics_torques(model, info.state, W)
    win = power.period_window(np.asarray(info.state.t), T)
    tau = np.asarray(info.torque)[win]
    for j in (1, 2):
        a, b = tau[:, j], tau_id[win, j]
        assert np.corrcoef(a, b)[0, 1] > 0.99
        assert 0.6 < (a @ b) / (a @ a) < 0.9
    F = np.sqrt(np.mean(np.sum(W[win, :, 1:] ** 2, axis=-1)))
    assert np.sqrt(np.mean(np.sum(base[win, 1:] ** 2, axis=-1))) < 0.15 * F


def test_fin_input_power_is_the_pressure_moment_about_the_fin_axis_times_the_mean_ray_rate():
    """Eq. 34 for a deformable fin as the paper takes it: tau = -(pressure moment about the fin's
    base axis), times the ray-averaged angular velocity. Caudal fin of the pufferfish tree with
    uniform rays (amplitude 0.3, phase 0.5, omega 32.8: phi_dot = 0.3 omega cos(omega t + 0.5)),
    axis z of the fin frame, at random states."""
    from finray.bodies.deform import FinRays, RayPolynomial

    model = swimmers.pufferfish_tree()
    fin = FinRays(theta_chord=(-0.6, 0.6), chord=(0.03, 0.03), amplitude=RayPolynomial((0.3,)),
                  phase=RayPolynomial((0.5,)), omega=32.8, thickness=0.004, axis="z")
    shapes = (None, None, None, fin)
    rng = np.random.default_rng(3)
    st = _random_states(model, rng, 5)
    Wp = rng.normal(size=(5, 4, 6))
    W = power.Wrenches(Wp, rng.normal(size=(5, 4, 6)))
    got = power.fin_input_power(model, shapes, st, W)
    poses = jax.jit(jax.vmap(lambda s: forward_kinematics(model, s).poses))(st)
    rate = 0.3 * 32.8 * np.cos(32.8 * np.asarray(st.t) + 0.5)
    want = -np.einsum("ta,ta->t", Wp[:, 3, :3], np.asarray(poses)[:, 3, :3, 2]) * rate
    np.testing.assert_allclose(got[:, 3], want, rtol=1e-10)
    assert not np.any(got[:, :3])
    total, per = power.input_power(model, st, np.zeros((5, 4)), shapes, W)
    # the pufferfish's hinges are prescribed: zero torque given, so only the fin term remains
    np.testing.assert_allclose(total, want, rtol=1e-10)


def test_deformation_power_is_placed_per_body_and_a_wrong_body_count_is_refused():
    """``power.deformation_power`` puts the shaped bodies' rows at their body indices (zero
    elsewhere), gives None without deformation, and names the counts when they disagree."""
    from finray.errors import ModelError

    model = swimmers.pufferfish_tree()
    shapes = (None, object(), None, object())  # two shaped bodies, 1 and 3
    pd = np.arange(12.0).reshape(3, 2, 2)
    out = power.deformation_power(model, shapes, pd)
    np.testing.assert_array_equal(out[:, [1, 3]], pd)
    assert not np.any(out[:, [0, 2]])
    assert power.deformation_power(model, shapes, None) is None
    with pytest.raises(ModelError, match="deformation power is given for 3 bodies, the shapes name 2"):
        power.deformation_power(model, shapes, np.zeros((3, 3, 2)))
