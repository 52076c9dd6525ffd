"""The reduced-order fluid of :mod:`finray.elongated` against Lighthill's elongated-body theory.

References for the numbers checked here (``methods.md`` 5.1, derived there from Lighthill
1960, J. Fluid Mech. 9, 305): a body towed at speed ``U`` with a small lateral wave
``h(x, t) = a(x) sin(k x - omega t)`` of phase speed ``c = omega / k`` feels the mean thrust
``T = 1/2 m(L) [<h_t^2> - U^2 <h_x^2>]_L``, works at the mean rate ``P = m(L) U <h_t w>_L``
(``w = h_t + U h_x``) and leaves the wake energy ``E = 1/2 m(L) U <w^2>_L`` per unit time;
its Froude efficiency ``T U / P`` is ``(1 + U / c) / 2``.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from finray import elongated
from finray.errors import ModelError
from finray.mbd import inertia
from finray.mbd.kinematics import Kinematics, forward_kinematics, momentum, world_twists
from finray.mbd.model import Base, Hinge, ModelBuilder
from finray.mbd.motion import MotionLaw, Sinusoid
from finray.mbd.state import impose_prescribed, initial_state
from finray.pytrees import pytree_dataclass

RHO = 1000.0


@pytree_dataclass
class Towing(MotionLaw):
    """``x(t) = -speed t``."""

    speed: float = 1.0

    def __call__(self, t):
        return -self.speed * t


def one_link(dim):
    b = ModelBuilder(dim=dim)
    props = (inertia.trapezoid_segment(1.0, 0.1, 0.1, 1.0) if dim == 2
             else inertia.box(1.0, 0.1, 0.1, 1.0))
    b.add_body("L", props)
    return b.build()


def test_added_mass_of_a_uniform_strip_is_its_moments():
    """``I_a`` of a uniform strip on [0, L]: ``m L``, ``m L^2 / 2``, ``m L^3 / 3`` per normal."""
    L, d, e = 0.3, 0.02, 0.01
    m_n, m_b = RHO * math.pi * d * d / 4, RHO * math.pi * e * e / 4
    I2 = elongated.added_mass_inertia(elongated.elongated_body(one_link(2), [("L", 0.0, L)], d, rho=RHO), 2)
    np.testing.assert_allclose(I2[0], m_n * np.array([[L**3 / 3, 0, L**2 / 2], [0, 0, 0], [L**2 / 2, 0, L]]),
                               rtol=1e-12, atol=1e-15)
    I3 = elongated.added_mass_inertia(elongated.elongated_body(one_link(3), [("L", 0.0, L)], d, e, rho=RHO), 3)
    want = np.zeros((6, 6))
    want[2, 2], want[2, 4], want[4, 4] = m_n * L**3 / 3, m_n * L**2 / 2, m_n * L  # sway and yaw
    want[1, 1], want[1, 5], want[5, 5] = m_b * L**3 / 3, -m_b * L**2 / 2, m_b * L  # heave and pitch
    want = want + np.triu(want, 1).T
    np.testing.assert_allclose(I3[0], want, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("dim", [2, 3])
def test_section_masses_are_those_of_the_solid_elliptic_slender_body(dim):
    """A uniform link of elliptic section (depth d, width e) on [0, L]: ``m = rho pi d e L / 4``,
    centre at ``L/2``, ``I_zz`` about the origin ``m (L^2/3 + e^2/16)``, ``I_xx = m (d^2 + e^2)/16``."""
    L, d, e, rho_b = 0.3, 0.02, 0.01, 1050.0
    model = one_link(dim)
    body = elongated.elongated_body(model, [("L", 0.0, L)], d, e, rho=RHO)
    heavy = elongated.with_section_masses(model, body, rho_b)
    m = rho_b * math.pi * d * e * L / 4
    assert float(heavy.mass[0]) == pytest.approx(m, rel=1e-12)
    assert float(heavy.volume[0]) == pytest.approx(m / rho_b, rel=1e-12)
    np.testing.assert_allclose(np.asarray(heavy.com[0]), [L / 2] + [0.0] * (dim - 1), atol=1e-15)
    I = np.asarray(heavy.inertia[0])
    izz = I[0, 0] if dim == 2 else I[2, 2]
    assert izz == pytest.approx(m * (L * L / 3 + e * e / 16), rel=1e-12)
    if dim == 3:
        assert I[0, 0] == pytest.approx(m * (d * d + e * e) / 16, rel=1e-12)
        assert I[1, 1] == pytest.approx(m * (L * L / 3 + d * d / 16), rel=1e-12)
    with pytest.raises(ModelError, match="body density must be positive"):
        elongated.with_section_masses(model, body, -1.0)


def _rigid_motion(dim):
    """World pose and body-axes twist of a link moving arbitrarily (functions of t)."""
    if dim == 2:
        def pose(t):
            th = 0.4 * jnp.sin(1.3 * t) + 0.2 * t
            c, s = jnp.cos(th), jnp.sin(th)
            return jnp.array([[c, -s], [s, c]]), jnp.array([0.3 * t + 0.1 * t * t, 0.05 * jnp.sin(2.0 * t)])
    else:
        def pose(t):
            from finray.mbd import spatial
            R = spatial.rot_z(0.4 * jnp.sin(1.3 * t)) @ spatial.mm(
                jnp.asarray(spatial.rot_y(0.3 * jnp.cos(0.7 * t))), jnp.asarray(spatial.rot_x(0.5 * t)))
            return R, jnp.array([0.3 * t, 0.05 * jnp.sin(2.0 * t), 0.1 * t * t])

    def twist(t):
        R, p = pose(t)
        Rd, pd = jax.jacfwd(pose)(t)
        W = R.T @ Rd  # body-axes angular velocity, skew
        vo = R.T @ pd
        if dim == 2:
            return jnp.concatenate([jnp.array([W[1, 0]]), vo])
        return jnp.concatenate([jnp.array([W[2, 1], W[0, 2], W[1, 0]]), vo])

    return pose, twist


@pytest.mark.parametrize("dim", [2, 3])
def test_kirchhoff_wrench_is_minus_the_rate_of_the_strips_fluid_momentum(dim):
    """Part 1 equals ``-d/dt sum m ds (V.n) n`` (force) and its moment about a fixed point."""
    model = one_link(dim)
    body = elongated.elongated_body(model, [("L", -0.2, 0.5)], lambda s: 0.02 + 0.03 * s, lambda s: 0.01 + s * s,
                                    rho=RHO, points=6)
    pose, twist = _rigid_motion(dim)
    x, mds = body.x[0], body.ds[0] * body.m_n[0]
    mbds = body.ds[0] * body.m_b[0]

    def impulse(t):  # fluid momentum of the strips, world axes; moment about the world origin
        R, p = pose(t)
        v = twist(t)
        if dim == 2:
            V = v[1:][None] + v[0] * jnp.stack([0 * x, x], -1)
            terms = [(mds, R[:, 1], V[:, 1])]
        else:
            r = jnp.stack([x, 0 * x, 0 * x], -1)
            V = v[3:][None] + jnp.cross(v[:3][None], r)
            terms = [(mds, R[:, 1], V[:, 1]), (mbds, R[:, 2], V[:, 2])]
        P = p[None] + jnp.stack([x, 0 * x] if dim == 2 else [x, 0 * x, 0 * x], -1) @ R.T
        force = sum(jnp.sum((m * w)[:, None] * n[None], 0) for m, n, w in terms)
        if dim == 2:
            mom = sum(jnp.sum(m * w * (P[:, 0] * n[1] - P[:, 1] * n[0])) for m, n, w in terms)
            return jnp.concatenate([jnp.array([mom]), force])
        mom = sum(jnp.sum(jnp.cross(P, (m * w)[:, None] * n[None]), 0) for m, n, w in terms)
        return jnp.concatenate([mom, force])

    for t in (0.3, 1.7):
        R, p = pose(t)
        nd = model.dim
        T = jnp.eye(nd + 1).at[:nd, :nd].set(R).at[:nd, nd].set(p)
        kin = Kinematics(T[None], jnp.eye(model.nv)[None], twist(t)[None])
        acc = jax.jacfwd(twist)(t)[None]
        W = elongated.reactive_wrenches(model, kin, acc, body)[0]  # world axes, about the link origin
        rate = -jax.jacfwd(impulse)(t)  # about the world origin
        if dim == 2:
            about_origin = jnp.concatenate([W[:1] + p[0] * W[2] - p[1] * W[1], W[1:]])
        else:
            about_origin = jnp.concatenate([W[:3] + jnp.cross(p, W[3:]), W[3:]])
        np.testing.assert_allclose(np.asarray(about_origin), np.asarray(rate), rtol=1e-10, atol=1e-12)


# --------------------------------------------------------------- a chain carrying a small wave
L, N, A, K, OMEGA, DEPTH = 1.0, 16, 0.01, 2 * math.pi, 2 * math.pi, 0.1


def _wave_phasors(x):
    """``h(x, t) = alpha cos(omega t) + beta sin(omega t)`` for ``a(x) = A sin^2(pi x / 2L)``."""
    a = A * np.sin(0.5 * math.pi * x / L) ** 2  # a(0) = a'(0) = 0, a'(L) = 0
    return a * np.sin(K * x), -a * np.cos(K * x)


def _sinusoid(p, q):
    """``p cos(omega t) + q sin(omega t)`` as a :class:`Sinusoid`."""
    return Sinusoid(float(math.hypot(p, q)), OMEGA, float(math.atan2(p, q)))


def wave_chain(base: Base, density=1.0, c_t=0.0, n=N):
    """n links of length L/N along +x, frames at their head ends, slopes of the wave's chords."""
    ds = L / n
    al, be = _wave_phasors(np.linspace(0.0, L, n + 1))
    slope_p, slope_q = np.diff(al) / ds, np.diff(be) / ds
    b = ModelBuilder(dim=2)
    props = inertia.trapezoid_segment(ds, 0.05, 0.05, density)
    b.add_body("S0", props)
    for j in range(1, n):
        law = _sinusoid(slope_p[j] - slope_p[j - 1], slope_q[j] - slope_q[j - 1])
        b.add_body(f"S{j}", props, parent=f"S{j - 1}", hinge=Hinge.at([ds, 0.0], mode="prescribed", law=law))
    base.laws["angle"] = _sinusoid(slope_p[0], slope_q[0])
    b.set_base(base)
    model = b.build(law_horizon=2 * math.pi / OMEGA)
    body = elongated.elongated_body(model, [(f"S{j}", 0.0, ds) for j in range(n)], DEPTH, rho=RHO,
                                    c_t=c_t)
    return model, body


def _towed_means(n, U):
    """Means over a period of the x force and of the power of the body on the fluid (lab frame)."""
    model, body = wave_chain(Base(modes={"x": "prescribed", "y": "fixed", "angle": "prescribed"},
                                  laws={"x": Towing(U)}), n=n)
    T = 2 * math.pi / OMEGA
    state0 = initial_state(model)

    def loads(t):
        st = state0._replace(t=t)
        reactive, ends, drag = elongated.hydrodynamic_wrenches(model, st, body)
        W = reactive + ends + drag
        st, _, _ = impose_prescribed(model, st)
        nu = world_twists(model, forward_kinematics(model, st))
        return jnp.sum(W[:, 1]), -jnp.sum(W * nu)

    fx, p_lab = jax.jit(jax.vmap(loads))(jnp.arange(64) * T / 64)
    return float(jnp.mean(fx)), float(jnp.mean(p_lab))


def test_towed_wave_gives_lighthills_thrust_power_and_froude_efficiency():
    """Towed at half the wave speed; 16 and 32 links: the errors fall at second order in the link length."""
    c = OMEGA / K
    U = 0.5 * c
    m = RHO * math.pi * DEPTH**2 / 4
    hx2 = 0.5 * (A * K) ** 2  # <h_x^2> at the tail, where a = A and a' = 0
    thrust = 0.5 * m * (c * c - U * U) * hx2
    power = m * U * c * (c - U) * hx2  # m U <h_t w>, h_t = -c h_x, w = (U - c) h_x
    wake = 0.5 * m * U * (c - U) ** 2 * hx2
    errors = {}
    for n in (16, 32):
        mean_fx, mean_p = _towed_means(n, U)
        p_body = mean_p - mean_fx * U  # the body's own (lateral) work: lab power plus the thrust's towing work
        errors[n] = (-mean_fx / thrust - 1, p_body / power - 1, mean_p / wake - 1,
                     -mean_fx * U / p_body / (0.5 * (1 + U / c)) - 1)
    # measured: 16 links +0.54%, +3.3%, +11.6%, -2.7%; 32 links -0.02%, +0.68%, +2.8%, -0.69%
    e32 = np.abs(errors[32])
    assert e32[0] < 0.01 and e32[1] < 0.015 and e32[2] < 0.04 and e32[3] < 0.01, errors
    for k in (1, 2, 3):  # power, wake energy, efficiency
        assert abs(errors[16][k]) > 3 * e32[k], errors


def test_free_surge_settles_where_lighthills_thrust_meets_the_skin_friction():
    """Self-propelled (x free): ``1/2 m <h_t^2 - U^2 h_x^2> = 1/2 rho C_t P L U^2`` at the mean speed."""
    c_t = 4e-4
    model, body = wave_chain(Base(modes={"x": "free", "y": "fixed", "angle": "prescribed"}), density=0.02,
                             c_t=c_t)
    T = 2 * math.pi / OMEGA
    state = initial_state(model)
    steps = 100
    final, recs = elongated.swim(model, body, state, T / steps, n_outputs=4 * steps // 5, steps_per_output=5)
    t = np.asarray(recs.state.t)
    x = np.asarray(recs.state.position)[:, 0]
    last = t >= t[-1] - T - 1e-9
    speed = -(x[last][-1] - x[last][0]) / (t[last][-1] - t[last][0])
    c = OMEGA / K
    m = RHO * math.pi * DEPTH**2 / 4
    hx2 = 0.5 * (A * K) ** 2
    drag = 0.5 * RHO * c_t * float(body.perimeter[0, 0]) * L  # times U^2
    lighthill = c * math.sqrt(0.5 * m * hx2 / (0.5 * m * hx2 + drag))
    assert 0.3 * c < lighthill < 0.8 * c
    assert speed == pytest.approx(lighthill, rel=0.01)  # measured 0.9971 of it, from the second period on


def test_bad_strips_are_refused_with_the_value():
    model = one_link(2)
    with pytest.raises(ModelError, match="density must be positive"):
        elongated.elongated_body(model, [("L", 0.0, 1.0)], 0.1, rho=0.0)
    with pytest.raises(ModelError, match="no body named 'tail'"):
        elongated.elongated_body(model, [("tail", 0.0, 1.0)], 0.1, rho=RHO)
    with pytest.raises(ModelError, match="two different finite ends"):
        elongated.elongated_body(model, [("L", 1.0, 1.0)], 0.1, rho=RHO)
    with pytest.raises(ModelError, match="listed twice"):
        elongated.elongated_body(model, [("L", 0.0, 1.0), ("L", 1.0, 2.0)], 0.1, rho=RHO)
    with pytest.raises(ModelError, match="depth must be finite and >= 0"):
        elongated.elongated_body(model, [("L", 0.0, 1.0)], lambda s: 0.1 - s, rho=RHO)
    with pytest.raises(ModelError, match="c_t must be >= 0"):
        elongated.elongated_body(model, [("L", 0.0, 1.0)], 0.1, rho=RHO, c_t=-1.0)


def _chain_3d(n=6, ds=0.05):
    """A 3D chain along +x, hinges about z, waving in the x-y plane, base free in all six DoF."""
    b = ModelBuilder(dim=3)
    props = inertia.box(ds, 0.01, 0.02, 1000.0)
    props = inertia.direct(props.mass, [0.5 * ds, 0.0, 0.0], props.inertia, props.volume)
    b.add_body("S0", props)
    for j in range(1, n):
        law = Sinusoid(0.3, 2 * math.pi, -0.8 * j)
        b.add_body(f"S{j}", props, parent=f"S{j - 1}", hinge=Hinge.at([ds, 0.0, 0.0], mode="prescribed", law=law))
    return b.build(law_horizon=1.0), ds


@pytest.mark.parametrize("dim", [2, 3])
def test_without_tail_term_or_drag_the_momentum_of_body_and_added_fluid_is_conserved(dim):
    """A body whose depth vanishes at head and tail feels only its Kirchhoff wrenches: the tree's
    momentum with the strips' added-mass momentum stays at its initial value (zero)."""
    from finray import swimmers
    if dim == 2:
        model = swimmers.carling_eel(ramp=None)
        ds, n = 0.01, 8
    else:
        model, ds = _chain_3d()
        n = 6
    length = n * ds
    body = elongated.elongated_body(model, [(f"S{j}", 0.0, ds) for j in range(n)],
                                    lambda s: 0.2 * length * np.sin(math.pi * s / length),
                                    lambda s: 0.05 * length * np.sin(math.pi * s / length), rho=RHO)
    assert body.head[2] == pytest.approx(0.0, abs=1e-20) and body.tail[2] == pytest.approx(0.0, abs=1e-20)
    aug = elongated.with_added_mass(model, body)
    from finray.mbd import zero_momentum_velocity
    state = initial_state(aug)
    state = state._replace(velocity=zero_momentum_velocity(aug, state))
    period = 1.2 if dim == 2 else 1.0
    drift = {}
    for steps in (400, 200):  # half a period at T/400 and at T/200 (one compiled program: 40 outputs of 5 steps)
        final, recs = elongated.swim(model, body, state, period / steps, n_outputs=40, steps_per_output=5)
        drift[steps] = float(np.max(np.abs(np.asarray(recs.momentum))[: 21 if steps == 200 else 41]))
    x = np.asarray(recs.state.position)
    assert np.ptp(x[:, 0]) > 1e-3 * length  # it moves
    # the scale: the momentum the body alone carries (it exchanges it with the fluid's)
    body_alone = jax.jit(jax.vmap(lambda s: momentum(model, forward_kinematics(model, s))))(recs.state)
    scale = float(np.max(np.abs(np.asarray(body_alone)[:, -dim:])))
    assert scale > 0
    # what is left is RK4's truncation: measured 8.0e-7 (2D) and 3.5e-7 (3D) of the scale over half a period
    # at T/200, 16.0 times less at T/400
    assert drift[200] < 1e-5 * scale, (drift, scale)
    assert drift[200] > 12 * drift[400], drift


def test_listing_the_links_tail_first_gives_the_same_loads():
    """Lighthill's force ``[m u w n - 1/2 m w^2 t]`` from head to tail is the same read from the other end
    (``s -> L - s`` turns ``t`` and ``u`` over): the strips listed tail first, each link's ends swapped."""
    model, body = wave_chain(Base(modes={"x": "prescribed", "y": "fixed", "angle": "prescribed"},
                                  laws={"x": Towing(0.5)}), n=4, c_t=0.01)
    ds = L / 4
    reverse = elongated.elongated_body(model, [(f"S{j}", ds, 0.0) for j in reversed(range(4))], DEPTH, rho=RHO,
                                       c_n=0.0, c_t=0.01)
    assert set(reverse.sign) == {-1.0} and reverse.tail[0] == 0 and body.tail[0] == 3
    state = initial_state(model)._replace(t=jnp.asarray(0.3))
    for a, b in zip(elongated.hydrodynamic_wrenches(model, state, body),
                    elongated.hydrodynamic_wrenches(model, state, reverse)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-10, atol=1e-14)
