"""Motion laws, mass properties, base modes, vmap/grad, and bad-input errors."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from finray import swimmers
from finray.errors import ModelError
from finray.mbd import (
    Base,
    Body,
    Hinge,
    build_model,
    hybrid_dynamics,
    inertia,
    initial_state,
    inverse_dynamics,
    rk4_step,
    simulate,
)
from finray.mbd.motion import (
    FourierSeries,
    MidlineHingeAngle,
    PDTracking,
    PeriodicSpline,
    Ramp,
    Sinusoid,
    evaluate,
    law_from_spec,
    torque_law_from_spec,
)

# ----------------------------------------------------------------- motion laws


@given(A=st.floats(0.1, 2), w=st.floats(0.1, 5), ph=st.floats(-3, 3), t=st.floats(0, 20))
@settings(max_examples=25, deadline=None)
def test_sinusoid_rates_are_exact(A, w, ph, t):
    x, xd, xdd = evaluate(Sinusoid(A, w, ph), t)
    assert np.isclose(x, A * math.sin(w * t + ph), atol=1e-12)
    assert np.isclose(xd, A * w * math.cos(w * t + ph), atol=1e-12)
    assert np.isclose(xdd, -A * w * w * math.sin(w * t + ph), atol=1e-11)


def test_fourier_series_rates():
    law = FourierSeries(0.1, [0.5, -0.2], [0.3, 0.05], 2.0)
    t = 0.37
    k = np.array([1, 2])
    x = 0.1 + np.sum(np.array([0.5, -0.2]) * np.cos(2 * k * t) + np.array([0.3, 0.05]) * np.sin(2 * k * t))
    xd = np.sum(-np.array([0.5, -0.2]) * 2 * k * np.sin(2 * k * t) + np.array([0.3, 0.05]) * 2 * k * np.cos(2 * k * t))
    got = evaluate(law, t)
    assert np.isclose(got[0], x, atol=1e-13) and np.isclose(got[1], xd, atol=1e-12)


def test_periodic_spline_interpolates_and_is_periodic_c2():
    T = 2.0
    ts = np.linspace(0, T, 41)[:-1]
    spline = PeriodicSpline.from_samples(ts, np.sin(2 * np.pi * ts / T), period=T)
    for t in (0.1, 0.77, 1.5):
        x, xd, xdd = evaluate(spline, t)
        w = 2 * np.pi / T
        assert abs(x - np.sin(w * t)) < 1e-5  # cubic spline error ~ h^4 f''''/384
        assert abs(xd - w * np.cos(w * t)) < 1e-3
        assert abs(xdd + w * w * np.sin(w * t)) < 5e-2
    # periodic: same value and rates one period later, continuous across the seam
    a, b = evaluate(spline, 0.3), evaluate(spline, 0.3 + 3 * T)
    assert np.allclose(a, b, atol=1e-9)
    lo, hi = evaluate(spline, T - 1e-9), evaluate(spline, T + 1e-9)
    assert np.allclose(lo, hi, atol=1e-6)


def test_midline_law_matches_eq20():
    law = MidlineHingeAngle(s=0.03, ds=0.01, length=0.08, period=1.2)
    t = 0.4
    y = lambda s: 0.125 * 0.08 * (s / 0.08 + 0.03125) / 1.03125 * math.sin(2 * math.pi * (s / 0.08 - t / 1.2))  # noqa: E731
    expect = math.atan((y(0.04) - y(0.03)) / 0.01) - math.atan((y(0.03) - y(0.02)) / 0.01)
    assert abs(float(law(t)) - expect) < 1e-14


def _chain_joints(conversion, t, n=8, l=0.08):
    """Joint positions of the eel's rigid chain from its hinge laws, head segment along the midline."""
    ds = l / n
    laws = [MidlineHingeAngle(s=i * ds, ds=ds, length=l, period=1.2, conversion=conversion) for i in range(1, n)]
    head = laws[0]
    phi = float(head.segment_angle(head.midline(ds, t) - head.midline(0.0, t)))  # the head segment's angle
    angles = [phi]
    for law in laws:
        angles.append(angles[-1] + float(law(t)))
    x = np.concatenate([[0.0], np.cumsum(ds * np.cos(angles))])
    y = float(head.midline(0.0, t)) + np.concatenate([[0.0], np.cumsum(ds * np.sin(angles))])
    return x, y, np.array([float(head.midline(i * ds, t)) for i in range(n + 1)])


def test_midline_arc_length_conversion_puts_the_joints_on_the_midline():
    # "arc_length": every joint of the rigid chain lies at the midline's lateral displacement
    # y(s_n) (s read as arc length), so the tail swings the full 0.125 l; eq. 20's atan gives
    # each segment a lateral rise dy / sqrt(1 + (dy/ds)^2) and a tail swing of 0.108 l
    # (computed here, head held along the midline's first chord).
    ts = np.linspace(0.0, 1.2, 96, endpoint=False)
    tails = {}
    for conversion in ("arc_length", "eq20"):
        tail = []
        for t in ts:
            x, y, y_mid = _chain_joints(conversion, t)
            if conversion == "arc_length":
                assert np.max(np.abs(y - y_mid)) < 1e-14
            tail.append(y[-1])
        tails[conversion] = (max(tail) - min(tail)) / 2 / 0.08
    assert tails["arc_length"] == pytest.approx(0.125, rel=2e-3)  # 96 samples of a period
    assert tails["eq20"] == pytest.approx(0.1077, abs=1e-3)
    # at small slopes the two agree to a relative (dy/ds)^2 (atan and asin differ at third order;
    # dy/ds < 2 pi A = 6.3e-3 here), and the static conversion survives jit
    small = [MidlineHingeAngle(s=0.03, ds=0.01, length=0.08, period=1.2, amplitude=1e-3, conversion=c)
             for c in ("eq20", "arc_length")]
    assert abs(float(small[0](0.4)) - float(small[1](0.4))) < (2 * math.pi * 1e-3) ** 2 * abs(float(small[0](0.4)))
    assert float(jax.jit(lambda law, t: law(t))(small[1], 0.4)) == pytest.approx(float(small[1](0.4)), rel=1e-12)
    with pytest.raises(ModelError, match="conversion = 'asin'"):
        MidlineHingeAngle(s=0.03, ds=0.01, length=0.08, period=1.2, conversion="asin")


def test_midline_max_rise_ratio_bounds_the_sampled_rise():
    for amplitude, s in ((0.125, 0.07), (0.3, 0.05), (0.2, 0.01)):
        law = MidlineHingeAngle(s=s, ds=0.01, length=0.08, period=1.2, amplitude=amplitude, conversion="arc_length")
        t = np.linspace(0.0, 1.2, 4001)
        rise = max(np.max(np.abs(np.asarray(law.midline(a + 0.01, t) - law.midline(a, t)))) for a in (s - 0.01, s))
        assert law.max_rise_ratio() == pytest.approx(rise / 0.01, rel=1e-5)


def test_ramp_eq21():
    base = Sinusoid(1.0, 2.0, 0.5)
    r = Ramp(base, 1.2)
    for t in (0.0, 0.3, 1.2, 2.0):
        beta = 0.5 * (1 - math.cos(math.pi * min(t, 1.2) / 1.2))
        assert abs(float(r(t)) - beta * float(base(t))) < 1e-14
    # rate continuous at the end of the ramp (beta' = 0 there)
    assert abs(evaluate(r, 1.2 - 1e-9)[1] - evaluate(r, 1.2 + 1e-9)[1]) < 1e-6


def test_laws_from_spec_and_errors():
    law = law_from_spec({"law": "sinusoid", "amplitude": 2.0, "omega": 3.0, "ramp": 1.0})
    assert isinstance(law, Ramp)
    spline = law_from_spec({"law": "spline", "times": [0, 1, 2], "values": [0, 1, 0]})
    assert isinstance(spline, PeriodicSpline)
    linear = law_from_spec({"law": "linear", "rate": 2.5, "offset": -1.0})  # a constant rate
    assert evaluate(linear, 0.7) == pytest.approx((-1.0 + 2.5 * 0.7, 2.5, 0.0), abs=1e-14)
    with pytest.raises(ModelError, match="law 'linear' needs parameter"):
        law_from_spec({"law": "linear", "offset": 1.0})
    with pytest.raises(ModelError, match="unknown motion law 'sine'.*sinusoid"):
        law_from_spec({"law": "sine"})
    with pytest.raises(ModelError, match="no parameter.*amplitud"):
        law_from_spec({"law": "sinusoid", "amplitud": 1.0})
    with pytest.raises(ModelError, match="needs parameter"):
        law_from_spec({"law": "fourier", "a0": 0.0})
    with pytest.raises(ModelError, match="unknown torque law"):
        torque_law_from_spec({"law": "spring"})
    pd = torque_law_from_spec({"law": "pd", "target": {"law": "sinusoid"}, "kp": 2.0})
    assert isinstance(pd, PDTracking)


# ----------------------------------------------------------------- mass properties


def test_trapezoid_segment_against_quadrature():
    L, w0, w1, rho = 0.01, 0.0064, 0.004, 1000.0
    mp = inertia.trapezoid_segment(L, w0, w1, rho)
    xs = np.linspace(0, L, 20001)
    w = w0 + (w1 - w0) * xs / L
    m = rho * np.trapezoid(w, xs)
    xc = rho * np.trapezoid(xs * w, xs) / m
    i_o = rho * np.trapezoid(xs**2 * w + w**3 / 12, xs)
    assert np.isclose(mp.mass, m, rtol=1e-8)
    assert np.isclose(mp.com[0], xc, rtol=1e-8)
    assert np.isclose(float(mp.inertia), i_o - m * xc**2, rtol=1e-6)


def test_shape_inertias_textbook():
    e = inertia.ellipse(2.0, 1.0, 3.0)  # semi-axes 1, 0.5: I = m (a^2 + b^2) / 4
    assert np.isclose(e.mass, 3 * math.pi * 0.5) and np.isclose(float(e.inertia), e.mass * 1.25 / 4)
    b = inertia.box(1.0, 2.0, 3.0, 2.0)
    assert np.isclose(b.mass, 12.0) and np.allclose(np.diag(b.inertia), 1.0 * np.array([13, 10, 5]))
    s = inertia.ellipsoid(1.0, 1.0, 1.0, 1.0)  # sphere: 2/5 m r^2
    assert np.allclose(np.diag(s.inertia), 0.4 * s.mass)


# ----------------------------------------------------------------- base modes


def test_prescribed_base_follows_its_laws_and_reaction_closes():
    """Towed reference body (case 3, eq. 23): heave and pitch prescribed, surge fixed."""
    heave = Sinusoid(0.02, 2 * math.pi, 0.0)
    pitch = Sinusoid(0.2618, 2 * math.pi, -math.pi / 2)
    model = swimmers.three_link(base=Base(modes={"x": "fixed", "y": "prescribed", "angle": "prescribed"},
                                          laws={"y": heave, "angle": pitch}))
    s = initial_state(model)
    _, recs = simulate(model, s, 1e-3, n_outputs=10, steps_per_output=50)
    t = np.asarray(recs.state.t)
    assert np.allclose(np.asarray(recs.state.position)[:, 1], 0.02 * np.sin(2 * np.pi * t), atol=1e-14)
    assert np.allclose(np.asarray(recs.state.orientation), 0.2618 * np.sin(2 * np.pi * t - np.pi / 2), atol=1e-14)
    assert np.allclose(np.asarray(recs.state.position)[:, 0], 0.0)
    # inverse dynamics with the hybrid accelerations reproduces the base reaction and torques
    st1 = type(s)(*[np.asarray(x)[5] for x in recs.state])
    dyn = hybrid_dynamics(model, st1)
    force, tau = inverse_dynamics(model, st1, dyn.base_acceleration, dyn.qdd)
    assert np.allclose(force, dyn.base_reaction, atol=1e-12)
    assert np.allclose(tau[1:], dyn.torque[1:], atol=1e-12)


def test_partly_constrained_base_free_surge():
    """Free surge with prescribed heave and pitch: the free row of the base force is zero."""
    model = swimmers.three_link(base=Base(modes={"y": "prescribed", "angle": "fixed"},
                                          laws={"y": Sinusoid(0.1, 1.0)}))
    s = initial_state(model)
    dyn = hybrid_dynamics(model, s)
    force, _ = inverse_dynamics(model, s, dyn.base_acceleration, dyn.qdd)
    assert abs(float(force[1])) < 1e-12  # x is free: nothing pushes it
    assert abs(float(dyn.base_reaction[0])) > 0  # the locked angle needs a torque


def test_3d_prescribed_rotation_matches_euler_angles():
    from finray.mbd import spatial

    laws = {"rx": Sinusoid(0.2, 1.0), "ry": Sinusoid(0.3, 2.0, 0.4), "rz": Sinusoid(0.5, 0.5)}
    model = build_model([Body("b", inertia.box(1, 0.5, 0.2, 1.0))], [-1], [None], dim=3,
                        base=Base(modes={k: "prescribed" for k in laws}, laws=laws))
    s = initial_state(model, t0=0.7)
    t = 0.7
    R_exp = spatial.rot_z(laws["rz"](t)) @ spatial.rot_y(laws["ry"](t)) @ spatial.rot_x(laws["rx"](t))
    assert np.allclose(spatial.quat_to_rot(s.orientation), R_exp, atol=1e-14)
    # world angular velocity: skew(w) = dR/dt R^T
    R_of = lambda tt: spatial.rot_z(laws["rz"](tt)) @ spatial.rot_y(laws["ry"](tt)) @ spatial.rot_x(laws["rx"](tt))  # noqa: E731
    dR = jax.jacfwd(R_of)(jnp.asarray(t))
    W = dR @ R_exp.T
    assert np.allclose(s.velocity[:3], [W[2, 1], W[0, 2], W[1, 0]], atol=1e-12)


# ----------------------------------------------------------------- vmap and grad


def test_step_vmaps_over_models_and_gait_parameters():
    amps = jnp.array([0.2, 0.5, 1.0])
    base = swimmers.three_link()

    def with_amp(a):
        laws = tuple(type(l)(a, l.omega, l.phase, l.offset) if isinstance(l, Sinusoid) else l for l in base.laws)
        return base.replace(laws=laws)

    models = jax.vmap(with_amp)(amps)
    s0 = initial_state(base)
    states = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (3,) + x.shape), s0)
    out = jax.jit(jax.vmap(lambda m, s: rk4_step(m, s, 0.01)))(models, states)
    for i in range(3):
        single = rk4_step(with_amp(amps[i]), s0, 0.01)
        assert np.allclose(out.velocity[i], single.velocity, atol=1e-14)


def test_step_is_differentiable_against_finite_difference():
    base = swimmers.three_link()

    def final_x(amp):
        laws = tuple(Sinusoid(amp, l.omega, l.phase, l.offset) if isinstance(l, Sinusoid) else l for l in base.laws)
        m = base.replace(laws=laws)
        s = initial_state(m)
        def body(s, _):
            return rk4_step(m, s, 0.05), None
        s, _ = jax.lax.scan(body, s, None, length=40)
        return s.orientation

    g = jax.grad(final_x)(0.8)
    h = 1e-5
    fd = (final_x(0.8 + h) - final_x(0.8 - h)) / (2 * h)
    assert abs(g - fd) < 1e-7 * max(1.0, abs(fd))
    assert abs(g) > 1e-3


# ----------------------------------------------------------------- bad input


def _props(dim=2):
    return inertia.ellipse(1.0, 0.1, 1.0) if dim == 2 else inertia.box(1, 1, 1, 1)


def test_cycle_in_parent_vector():
    bodies = [Body(n, _props()) for n in "abcd"]
    with pytest.raises(ModelError, match="cycle"):
        build_model(bodies, [-1, 2, 3, 1], [None] * 4)


def test_no_or_two_reference_bodies():
    bodies = [Body(n, _props()) for n in "ab"]
    with pytest.raises(ModelError, match="exactly one reference body"):
        build_model(bodies, [-1, -1], [None, None])
    with pytest.raises(ModelError, match="out of range"):
        build_model(bodies, [-1, 5], [None, None])


def test_zero_total_mass():
    with pytest.raises(ModelError, match="total mass must be positive"):
        build_model([Body("a", inertia.massless(2))], [-1], [None])
    with pytest.raises(ModelError, match="body 'a'.*mass must be >= 0"):
        build_model([Body("a", inertia.direct(-1.0, [0, 0], 1.0))], [-1], [None])


def test_inertia_not_positive_definite():
    bad = inertia.direct(1.0, np.zeros(3), np.diag([1.0, -0.5, 1.0]))
    with pytest.raises(ModelError, match="body 'fin'.*not positive definite"):
        build_model([Body("b", _props(3)), Body("fin", bad)], [-1, 0], [None, Hinge(mode="fixed")], dim=3)
    tri = inertia.direct(1.0, np.zeros(3), np.diag([1.0, 1.0, 5.0]))
    with pytest.raises(ModelError, match="triangle inequality"):
        build_model([Body("b", tri)], [-1], [None], dim=3)


def test_unknown_hinge_mode_names_the_hinge():
    with pytest.raises(ModelError, match="hinge of body 'tail'.*unknown hinge mode 'spring'"):
        build_model([Body("b", _props()), Body("tail", _props())], [-1, 0], [None, Hinge(mode="spring")])


def test_non_finite_motion_law():
    law = Sinusoid(float("nan"), 1.0)
    with pytest.raises(ModelError, match="hinge of body 'tail'.*not finite"):
        build_model([Body("b", _props()), Body("tail", _props())], [-1, 0],
                    [None, Hinge(mode="prescribed", law=law)])
    with pytest.raises(ModelError, match="not finite"):
        build_model([Body("b", _props()), Body("tail", _props())], [-1, 0],
                    [None, Hinge(mode="prescribed", law=Sinusoid(1.0, 1.0, 0.0, float("inf")))])


def test_massless_passive_leaf_is_rejected_but_massless_intermediate_works():
    with pytest.raises(ModelError, match="carries no mass"):
        build_model([Body("b", _props()), Body("ghost", inertia.massless(2))], [-1, 0],
                    [None, Hinge(mode="passive", stiffness=1.0)])
    # two hinges in a row through a massless body: a 2-DoF joint in 3D
    m = build_model(
        [Body("b", _props(3)), Body("gimbal", inertia.massless(3)), Body("fin", _props(3))], [-1, 0, 1],
        [None, Hinge.mdh(mode="passive", stiffness=1.0),
         Hinge.mdh(alpha=math.pi / 2, d=0.0, mode="passive", stiffness=2.0, rest_angle=0.2)], dim=3)
    s = initial_state(m, q=[0.0, 0.3, -0.1])
    dyn = hybrid_dynamics(m, s)
    assert np.all(np.isfinite(np.asarray(dyn.qdd)))


def test_base_mode_errors():
    with pytest.raises(ModelError, match="unknown degree of freedom 'z'"):
        swimmers.three_link(base=Base(modes={"z": "fixed"}))
    with pytest.raises(ModelError, match="is prescribed but has no law"):
        swimmers.three_link(base=Base(modes={"x": "prescribed"}))
    with pytest.raises(ModelError, match="unknown mode 'locked'"):
        swimmers.three_link(base=Base(modes={"x": "locked"}))
