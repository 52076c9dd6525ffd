"""Coupled runs on one side of a symmetry plane (``simulate_coupled(symmetry=...)``,
``domain.symmetry``): bodies cut by a slip face named a mirror plane, their window sums completed
with the mirror images (``coupling.mirror_vectors``, ``check_mirror_symmetry``).

The reference is the same problem on the whole domain: in float64 the half domain must give the
whole domain's flow, forces, torques and momenta to round-off, as the slip face's ghost cells are
the mirror images of the interior."""

from __future__ import annotations

import numpy as np
import pytest

from finray import coupling, power
from finray.casefile import load_setup, shipped_case_text
from finray.errors import CaseError, FinrayError, ModelError
from finray.io.vtk import ImageData, unfold_mirrors

CUPPING = shipped_case_text("caudal-cupping")
# the towed peduncle and its cupping fin (paper case 3) on a small grid, h = 1 cm, the fin 2 cells thick
SMALL = {"domain.h": 0.01, "bodies[1].shape.thickness": 0.02, "time.periods": 0.04, "time.steps_per_period": 100}


def _cupping(half: bool, **more):
    over = {**SMALL, "domain.size": [0.3, 0.16, 0.08 if half else 0.16],
            "domain.reference_at": [0.06, 0.08, 0.0 if half else 0.08], **more}
    if not half:
        over["domain.symmetry"] = None
    return load_setup(CUPPING, over, label="case file test")


def _run(s, steps=None):
    return coupling.simulate_coupled(s.model, s.shapes, s.grid, s.flow, s.state, s.dt, steps or s.n_steps,
                                     chunk=steps or s.n_steps, config=s.config, symmetry=s.symmetry, follow=s.follow,
                                     follow_time=s.period)


def test_half_domain_equals_the_whole_one():
    # float64, 4 steps of the impulsive start (the largest loads): the fin's cupping makes its
    # surface concave across the plane, so the surface-stress samples reach below the first
    # cells and need the odd strain-rate components continued across it (clamped samples alone
    # give a viscous force off by 8e-5 here)
    whole, half = _cupping(False, **{"domain.precision": "float64"}), _cupping(True, **{"domain.precision": "float64"})
    assert half.symmetry == ("z-",) and half.grid.shape[2] * 2 == whole.grid.shape[2]
    (cw, [iw]), (ch, [ih]) = _run(whole), _run(half)

    def rel(a, b):
        a, b = np.asarray(a), np.asarray(b)
        return float(np.max(np.abs(a - b)) / np.max(np.abs(a)))

    for k in ("torque", "base_force", "momentum", "constraint_force", "deformation_power"):
        assert rel(getattr(iw, k), getattr(ih, k)) < 1e-12, k
    for k in ("pressure", "viscous", "moment_pressure", "moment_viscous"):
        assert rel(getattr(iw.forces, k), getattr(ih.forces, k)) < 1e-12, k
    # the components the mirror reverses vanish on the whole body: F_z, M_x, M_y
    assert np.max(np.abs(np.asarray(ih.forces.pressure)[..., 2])) == 0.0
    assert np.max(np.abs(np.asarray(ih.forces.moment_pressure)[..., :2])) == 0.0
    assert np.max(np.abs(np.asarray(iw.forces.pressure)[..., 2])) < 1e-12 * np.max(np.abs(np.asarray(iw.forces.pressure)))
    nz = half.grid.shape[2]
    for a in range(3):
        uw, uh = np.asarray(cw.fluid.u[a]), np.asarray(ch.fluid.u[a])
        assert rel(uw[:, :, uw.shape[2] - uh.shape[2]:], uh) < 1e-12, a
    assert rel(np.asarray(cw.fluid.p)[:, :, nz:] - np.asarray(cw.fluid.p)[:, :, nz:].mean(),
               np.asarray(ch.fluid.p) - np.asarray(ch.fluid.p).mean()) < 1e-10
    # the fluid's energy budget of the half domain is the whole problem's (power.fluid_energy)
    ew = power.fluid_energy(whole.model, whole.shapes, whole.grid, cw, whole.flow)
    eh = power.fluid_energy(half.model, half.shapes, half.grid, ch, half.flow, symmetry=half.symmetry)
    eh1 = power.fluid_energy(half.model, half.shapes, half.grid, ch, half.flow)
    for k in ("kinetic", "dissipation", "total_kinetic"):
        assert rel(getattr(ew, k), getattr(eh, k)) < 1e-12, k
        assert abs(float(getattr(eh1, k)) / float(getattr(ew, k)) - 0.5) < 1e-12, k


def test_fluid_energy_refuses_a_symmetry_plane_that_is_not_a_slip_face():
    from finray.fluid import flow

    half = _cupping(True)
    cs = coupling.CoupledState(half.state, flow.initial_state(half.grid))
    with pytest.raises(ModelError, match="x-"):
        power.fluid_energy(half.model, half.shapes, half.grid, cs, half.flow, symmetry=("x-",))


@pytest.mark.parametrize("d", [2, 3])
def test_mirror_signs_map_a_rigid_velocity_field_to_its_image(d):
    # u(x) = v + omega x x; the image field R u(R x) is the rigid field of the twist S [omega; v]
    rng = np.random.default_rng(3)
    for axis in range(d):
        R = np.eye(d)
        R[axis, axis] = -1.0
        S = coupling.mirror_signs(d, axis)
        xi = rng.normal(size=3 if d == 2 else 6)
        x = rng.normal(size=(5, d))

        def field(tw, pts):
            if d == 2:
                return tw[1:] + tw[0] * np.stack([-pts[:, 1], pts[:, 0]], -1)
            return tw[3:] + np.cross(tw[:3], pts)

        assert np.allclose(field(xi, x @ R) @ R, field(S * xi, x), atol=1e-14)


def test_symmetric_components_double_and_the_others_cancel():
    v = np.arange(1.0, 7.0)[None]
    out = np.asarray(coupling.mirror_vectors(v, ((2, 0),), 3))
    assert np.allclose(out, [[0.0, 0.0, 6.0, 8.0, 10.0, 0.0]])  # [M; F]: M_z, F_x, F_y doubled
    M = np.arange(36.0).reshape(1, 6, 6)
    out = np.asarray(coupling.mirror_matrices(M, ((2, 0),), 3))[0]
    keep = np.array([0, 0, 1, 1, 1, 0], bool)  # the block of the symmetric components, and the other
    assert np.allclose(out[np.ix_(keep, keep)], 2 * M[0][np.ix_(keep, keep)])
    assert np.allclose(out[np.ix_(~keep, ~keep)], 2 * M[0][np.ix_(~keep, ~keep)])
    assert np.allclose(out[np.ix_(keep, ~keep)], 0.0)


@pytest.mark.parametrize("override, error, message", [
    ({"domain.symmetry": ["w-"]}, CaseError, r"domain.symmetry\[0\] = 'w-': expected one of"),
    ({"domain.symmetry": ["x-"]}, CaseError, "symmetry face x- must be a slip wall .* got 'inflow'"),
    ({"domain.symmetry": ["z-", "z+"]}, CaseError, "symmetry planes on both z faces"),
    ({"domain.reference_at": [0.06, 0.08, 0.01]}, ModelError,
     "body 'peduncle' has its origin \\+0.01 off the symmetry plane z- at the start"),
    ({"base.rx": {"mode": "prescribed", "law": {"type": "sinusoid", "amplitude": 0.1, "omega": 6.28, "phase": 0.0}}},
     ModelError, r"body 'peduncle' is not symmetric about the symmetry plane z- at t = 0.137 \(its prescribed motion\)"),
    ({"domain.follow": [True, False, True]}, ModelError, "cannot follow the swimmer along z: that axis is normal"),
    ({"domain.symmetry": None}, FinrayError,
     r"body 'peduncle' reaches the domain boundary z-.*name it a symmetry plane: symmetry=\('z-',\)"),
])
def test_bad_symmetry_is_refused_with_the_number_that_is_wrong(override, error, message):
    over = {**SMALL, "domain.size": [0.3, 0.16, 0.08], "domain.reference_at": [0.06, 0.08, 0.0], **override}
    with pytest.raises(error, match=message):
        _run(load_setup(CUPPING, over, label="case file test"), steps=1)


def test_symmetry_names_a_face_of_the_case_dimension():
    text = shipped_case_text("three-link")
    with pytest.raises(CaseError, match="domain.symmetry: 'z-' is not a face in 2D"):
        load_setup(text, {"domain.symmetry": ["z-"]}, label="case file test")


def test_snapshot_is_unfolded_across_the_plane():
    rng = np.random.default_rng(0)
    vel, vort, p = rng.normal(size=(2, 3, 2, 3)), rng.normal(size=(2, 3, 2, 3)), rng.normal(size=(2, 3, 2))
    img = ImageData((0.0, 0.0, 0.0), 0.5, (2, 3, 2), {"velocity": vel, "vorticity": vort, "pressure": p})
    full = unfold_mirrors(img, ["z-"])
    assert full.shape == (2, 3, 4) and full.origin == (0.0, 0.0, -1.0)
    assert np.allclose(full.coords(2), [-0.75, -0.25, 0.25, 0.75])
    assert np.allclose(full.arrays["pressure"][:, :, 2:], p) and np.allclose(full.arrays["pressure"][:, :, 1], p[:, :, 0])
    # the image of cell k is cell -1 - k: velocity (u, v, -w), vorticity (-wx, -wy, wz)
    assert np.allclose(full.arrays["velocity"][:, :, 1], vel[:, :, 0] * [1, 1, -1])
    assert np.allclose(full.arrays["vorticity"][:, :, 0], vort[:, :, 1] * [-1, -1, 1])
    # a high face: the image appended after the last cell
    high = unfold_mirrors(img, [(1, 1)])
    assert high.shape == (2, 6, 2) and high.origin == img.origin
    assert np.allclose(high.arrays["velocity"][:, 3], vel[:, 2] * [1, -1, 1])


def test_free_swimmer_on_half_a_domain_moves_as_on_the_whole_one():
    """A self-propelled body with a beating fin-ray caudal fin (case 3's law, even in the ray angle),
    every base degree of freedom free, symmetric about z = 0: on the half z >= 0 the mirror-completed grid inertia and
    mask momentum give the tree the whole domain's velocities (float64, round-off). The degrees of
    freedom the mirror reverses (w, omega_x, omega_y) stay exactly 0 there, and are round-off on the
    whole domain."""
    import jax.numpy as jnp

    from finray.bodies import geometry as geo
    from finray.bodies.deform import FinRays, RayPolynomial
    from finray.fluid import flow
    from finray.fluid.grid import Grid
    from finray.mbd import Body, Hinge, build_model, inertia, initial_state

    deg = np.pi / 180
    fin = FinRays(theta_chord=jnp.array([-37.5, 37.5]) * deg, chord=jnp.array([0.35, 0.35]),
                  amplitude=RayPolynomial((16.0, -0.4677, 0.0068), degrees=True, even=True), phase=RayPolynomial((0.0,)),
                  omega=2 * np.pi, thickness=0.25)
    model = build_model([Body("body", inertia.ellipsoid(0.5, 0.15, 0.12, 1.0)), Body("caudal", inertia.box(.3, .1, .4, 1.))],
                        [-1, 0], [None, Hinge.at([-0.5, 0.0, 0.0], angle=np.pi, mode="fixed")], dim=3)
    shapes = (geo.Ellipsoid(0.5, 0.15, 0.12), fin)
    n = 12
    runs = {}
    for half in (False, True):
        nz = 9 if half else 18
        grid = Grid((3 * n, 18, nz), 1 / n, [("periodic",) * 2, ("periodic",) * 2, ("slip",) * 2],
                    origin=(-1.5, -0.75, 0.0 if half else -0.75), dtype=jnp.float64)
        runs[half] = coupling.simulate_coupled(model, shapes, grid, flow.params(grid, nu=0.01), initial_state(model),
                                               0.01, 8, chunk=8, symmetry=("z-",) if half else ())
    (cw, [iw]), (ch, [ih]) = runs[False], runs[True]
    vw, vh = np.asarray(iw.state.velocity), np.asarray(ih.state.velocity)  # (steps, [omega; v])
    moving = [2, 3, 4]  # omega_z, u, v
    assert np.max(np.abs(vw[:, moving])) > 1e-4  # the fin has set the body moving
    assert np.max(np.abs(vw - vh)) < 1e-12 * np.max(np.abs(vw[:, moving]))
    assert np.max(np.abs(vh[:, [0, 1, 5]])) == 0.0
    assert np.max(np.abs(vw[:, [0, 1, 5]])) < 1e-12 * np.max(np.abs(vw[:, moving]))
    assert np.max(np.abs(np.asarray(iw.torque) - np.asarray(ih.torque))) < 1e-12 * np.max(np.abs(np.asarray(iw.torque)))
