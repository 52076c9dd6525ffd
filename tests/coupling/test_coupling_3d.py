"""3D coupling: a rigid body with a deforming caudal fin (fin-ray model) in a periodic box."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from finray import coupling
from finray.bodies import geometry as geo
from finray.bodies.deform import FinRays, RayPolynomial
from finray.fluid import flow
from finray.fluid.grid import Grid
from finray.mbd import Body, Hinge, build_model, inertia, initial_state


def test_deforming_fin_swimmer_conserves_momentum_3d():
    body = inertia.ellipsoid(0.5, 0.15, 0.12, 1.0)
    fin_props = inertia.box(0.3, 0.1, 0.4, 1.0)
    deg = math.pi / 180
    fin = FinRays(theta_chord=jnp.array([-37.5, 37.5]) * deg, chord=jnp.array([0.35, 0.35]),
                  amplitude=RayPolynomial((16.0, -0.4677, 0.0068), degrees=True),  # case 3 law (eq. 25)
                  phase=RayPolynomial((0.0,)), omega=2 * math.pi, thickness=0.1)
    model = build_model([Body("body", body), Body("caudal", fin_props)], [-1, 0],
                        [None, Hinge.at([-0.5, 0.0, 0.0], angle=math.pi, mode="fixed")], dim=3)
    shapes = (geo.Ellipsoid(0.5, 0.15, 0.12), fin)
    n = 20
    grid = Grid((3 * n, 30, 30), 1 / n, [("periodic", "periodic")] * 3, origin=(-1.5, -0.75, -0.75),
                dtype=jnp.float64)
    prm = flow.params(grid, nu=0.01)
    cs, hist = coupling.simulate_coupled(model, shapes, grid, prm, initial_state(model), 0.01, 40, chunk=40)
    u = cs.fluid.u
    total = [float(jnp.sum(c)) for c in u]
    scale = sum(float(jnp.sum(jnp.abs(c))) for c in u)
    assert scale > 1e-2  # the fin has set the fluid moving
    assert max(abs(x) for x in total) < 1e-10 * scale
    assert float(np.max(np.asarray(hist[-1].max_div))) < 1e-10
    # the body recoils laterally (y) from the beating fin and stays finite
    assert np.all(np.isfinite(np.asarray(cs.mbd.velocity)))
    assert abs(float(cs.mbd.velocity[4])) > 1e-5


# a fin whose rays all turn by phi(t) = A sin(omega t + psi): a flat sheet turning rigidly about its
# base axis, behind an ellipsoidal body, in a periodic float64 box (the two tests below)
_TURN = dict(amp=0.4, psi=0.3, omega=2 * math.pi)
_HINGE_AT = [-0.5, 0.0, 0.0]


def _turning_fin(amp):
    return FinRays(theta_chord=jnp.array([-0.6, 0.6]), chord=jnp.array([0.35, 0.35]),
                   amplitude=RayPolynomial((amp,)), phase=RayPolynomial((_TURN["psi"],)), omega=_TURN["omega"],
                   thickness=0.1)


def _body_and_fin(hinge):
    bodies = [Body("body", inertia.ellipsoid(0.5, 0.15, 0.12, 1.0)), Body("caudal", inertia.box(0.3, 0.1, 0.4, 1.0))]
    return build_model(bodies, [-1, 0], [None, hinge], dim=3)


def _periodic_box():
    n = 20
    return Grid((3 * n, 30, 30), 1 / n, [("periodic", "periodic")] * 3, origin=(-1.5, -0.75, -0.75),
                dtype=jnp.float64)


def test_deformation_power_of_a_rigidly_turning_fin_is_its_moment_times_the_rate():
    """``CoupledInfo.deformation_power`` (``sum f . u_def`` over the interface band) of a fin
    whose rays all turn by the same angle, a rigid rotation about its base axis ``k``: it equals
    the surface-stress moment about the fin origin along ``k`` times ``phi_dot``, for the pressure
    and viscous parts separately (round-off, float64). With eq. 34 then ``-P_def`` (pressure) is
    the fin input power of ``power.fin_input_power``; the power columns add it to ``P_h``."""
    from finray import power
    from finray.mbd import forward_kinematics

    amp, psi, omega = _TURN["amp"], _TURN["psi"], _TURN["omega"]
    model = _body_and_fin(Hinge.at(_HINGE_AT, angle=math.pi, mode="fixed"))
    shapes = (geo.Ellipsoid(0.5, 0.15, 0.12), _turning_fin(amp))
    grid = _periodic_box()
    _, hist = coupling.simulate_coupled(model, shapes, grid, flow.params(grid, nu=0.01), initial_state(model),
                                        0.01, 12, chunk=12)
    info = power.stack_infos(hist)
    st = info.state
    pd = np.asarray(info.deformation_power)  # (T, 2 bodies, pressure | viscous)
    assert np.all(pd[:, 0] == 0)  # the rigid body has no deformation velocity
    poses = np.asarray(jax.vmap(lambda s: forward_kinematics(model, s).poses)(st))
    k = poses[:, 1, :3, 2]  # the fin frame's z axis in world axes: its base axis
    rate = amp * omega * np.cos(omega * np.asarray(st.t) + psi)
    for part, M in ((0, info.forces.moment_pressure), (1, info.forces.moment_viscous)):
        want = np.einsum("ta,ta->t", np.asarray(M)[:, 1], k) * rate
        assert np.max(np.abs(want)) > 1e-4  # the fin works on the fluid
        np.testing.assert_allclose(pd[:, 1, part], want, rtol=1e-9, atol=1e-12 * np.max(np.abs(want)))
    cols = power.step_columns(model, shapes, hist)
    np.testing.assert_allclose(cols["P_def_caudal"], pd[:, 1].sum(axis=-1), rtol=1e-12)
    np.testing.assert_allclose(cols["P_h_deformation"], cols["P_def_caudal"], rtol=1e-12)
    W = power.hydrodynamic_wrenches(model, shapes, info.forces)
    rigid = power.hydrodynamic_power(model, st, W.total)
    np.testing.assert_allclose(cols["P_h"], rigid + cols["P_def_caudal"], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(-pd[:, 1, 0], cols["P_in_fin_caudal"], rtol=1e-9,
                               atol=1e-12 * np.max(np.abs(pd[:, 1, 0])))


def test_rigidly_turning_fin_rays_move_as_the_same_fin_on_a_prescribed_hinge():
    """The deformation path of the coupling against its rigid path. A fin whose rays all turn by
    the same ``phi(t) = A sin(omega t + psi)`` about its base axis is a flat sheet turning rigidly
    about that axis: as a deforming body fixed to a free swimmer (mask from the turned sheet,
    deformation velocity ``phi_dot k x r`` subtracted in the mask momentum and added to the
    penalised velocity) it must give the fluid, the swimmer and the per-body records that the same
    sheet at rest (``A = 0``) gives on a hinge prescribed to turn by ``phi(t)``, whose motion enters
    through the tree's twists and grid inertia. Float64: agreement to round-off after 10 steps."""
    from finray import power
    from finray.mbd.motion import Sinusoid

    amp, psi, omega = _TURN["amp"], _TURN["psi"], _TURN["omega"]
    deforming = _body_and_fin(Hinge.at(_HINGE_AT, angle=math.pi, mode="fixed"))
    hinged = _body_and_fin(Hinge.at(_HINGE_AT, angle=math.pi, mode="prescribed", law=Sinusoid(amp, omega, psi)))
    grid = _periodic_box()
    prm = flow.params(grid, nu=0.01)
    runs = [coupling.simulate_coupled(model, (geo.Ellipsoid(0.5, 0.15, 0.12), _turning_fin(a)), grid, prm,
                                      initial_state(model), 0.01, 10, chunk=10)
            for model, a in ((deforming, amp), (hinged, 0.0))]
    (cs_d, hist_d), (cs_h, hist_h) = runs
    for a in range(3):
        scale = float(jnp.max(jnp.abs(cs_h.fluid.u[a])))
        assert scale > 1e-2  # the turning fin has set the fluid moving
        np.testing.assert_allclose(cs_d.fluid.u[a], cs_h.fluid.u[a], rtol=0, atol=1e-12 * scale)
    nu_d, nu_h = np.asarray(cs_d.mbd.velocity), np.asarray(cs_h.mbd.velocity)
    assert np.max(np.abs(nu_h)) > 1e-2  # the swimmer recoils
    np.testing.assert_allclose(nu_d, nu_h, rtol=0, atol=1e-12 * np.max(np.abs(nu_h)))
    np.testing.assert_allclose(cs_d.mbd.position, cs_h.mbd.position, rtol=0, atol=1e-14)
    i_d, i_h = power.stack_infos(hist_d), power.stack_infos(hist_h)
    for field in ("momentum", "constraint_force"):
        x, y = np.asarray(getattr(i_d, field)), np.asarray(getattr(i_h, field))
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-10 * np.max(np.abs(y)))
    for part in ("pressure", "viscous"):
        x, y = np.asarray(getattr(i_d.forces, part)), np.asarray(getattr(i_h.forces, part))
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-10 * np.max(np.abs(y)))
