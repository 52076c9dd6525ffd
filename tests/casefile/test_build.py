"""Every kind of shape, law, hinge mode and base mode in a case file builds what the Python API builds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from finray.bodies import geometry as geo
from finray.bodies.deform import FinRays, RayCosine, RayPolynomial
from finray.casefile import build_setup, dump_case, load_case
from finray.mbd import inertia, spatial
from finray.mbd.motion import (ConstantTorque, FourierSeries, Linear, PDTracking, PeriodicSpline, Ramp, Sinusoid,
                               SinusoidTorque, evaluate)

TWO_D = """\
name = "kitchen-sink-2d"
length = 0.5
[[bodies]]
name = "head"
shape = { type = "naca", chord = 0.5, thickness = 0.12, points = 40 }
density = 1100.0
[[bodies]]
name = "spring"
parent = "head"
shape = { type = "polygon", vertices = [[0.0, -0.02], [0.2, -0.01], [0.2, 0.01], [0.0, 0.02]], offset = [0.01, 0.0], angle = 0.1 }
density_ratio = 1.2
hinge = { at = [0.5, 0.0], mode = "passive", stiffness = 2.0, damping = 0.1, rest_angle = 0.05 }
[[bodies]]
name = "motor"
parent = "head"
shape = { type = "union", parts = [{ type = "circle", radius = 0.02 }, { type = "box", size = [0.1, 0.02], offset = [0.05, 0.0] }] }
mass = 0.3
com = [0.04, 0.0]
inertia = 2e-4
hinge = { at = [0.0, 0.0], angle = 3.141592653589793, mode = "torque", torque = { type = "pd", kp = 1.0, kd = 0.1, target = { type = "fourier", a0 = 0.0, a = [0.2, 0.05], b = [0.0, 0.1], omega = 6.0 } } }
[[bodies]]
name = "tab"
parent = "spring"
shape = { type = "wedge", length = 0.05, height_start = 0.02, height_end = 0.0 }
mass_shape = { type = "box", size = [0.05, 0.01] }
density_ratio = 1.0
hinge = { at = [0.2, 0.0], mode = "prescribed", law = { type = "spline", times = [0.0, 0.3, 0.6], values = [0.0, 0.2, -0.1], period = 1.0, ramp = 0.5 } }
[[bodies]]
name = "fixed"
parent = "head"
hinge = { at = [0.25, 0.02], mode = "fixed" }
shape = { type = "ellipse", length = 0.04, width = 0.01 }
density_ratio = 1.0
[base]
angle = "fixed"
y = { mode = "prescribed", law = { type = "sinusoid", amplitude = 0.01, omega = 6.0, phase = 0.5 } }
[fluid]
density = 1000.0
kinematic_viscosity = 1e-6
[domain]
size = [1.0, 0.5]
origin = [-0.25, -0.25]
h = 0.01
boundaries = { x = [{ kind = "inflow", velocity = [0.1, 0.0] }, "outflow"], y = [{ kind = "noslip", velocity = [0.1, 0.0] }, "slip"] }
precision = "float64"
[time]
duration = 0.5
dt = 0.001
chunk = 25
[solver]
advection = "upwind"
time_scheme = "rk3"
mask_shift = 0.5
lift_origin = "surface"
"""


def test_a_linear_law_turns_the_base_at_a_constant_rate():
    text = TWO_D.replace('angle = "fixed"', 'angle = { mode = "prescribed", law = { type = "linear", rate = 0.5 } }')
    assert text != TWO_D
    m = build_setup(load_case(text)).model
    assert m.base_mode[0] == "prescribed" and m.base_laws[0] == Linear(0.5, 0.0)


def test_two_d_case_builds_every_kind():
    s = build_setup(load_case(TWO_D))
    m = s.model
    assert m.names == ("head", "spring", "motor", "tab", "fixed")
    assert m.hinge_mode == ("root", "passive", "torque", "prescribed", "prescribed")
    assert m.base_mode == ("fixed", "free", "prescribed")
    # masses: naca polygon x absolute density; placed polygon x ratio x fluid density; direct; mass_shape
    naca = inertia.polygon(geo.naca_outline(0.5, 0.12, 40), 1100.0)
    poly = inertia.polygon([[0.0, -0.02], [0.2, -0.01], [0.2, 0.01], [0.0, 0.02]], 1200.0)
    R = np.asarray(spatial.rot_2d(0.1))
    np.testing.assert_allclose(m.mass, [naca.mass, poly.mass, 0.3, inertia.rectangle(0.05, 0.01, 1000.0).mass,
                                        inertia.ellipse(0.04, 0.01, 1000.0).mass], rtol=1e-14)
    np.testing.assert_allclose(m.com[1], R @ poly.com + [0.01, 0.0], rtol=1e-14)
    np.testing.assert_allclose(m.com[2], [0.04, 0.0])
    assert float(m.volume[2]) == 0.0  # direct mass of a union: no volume formula, density ratio 1
    np.testing.assert_allclose([m.stiffness[1], m.damping[1], m.rest_angle[1]], [2.0, 0.1, 0.05])
    # hinge placements: at + angle
    np.testing.assert_allclose(m.parent_pose[2][:2, :2], spatial.rot_2d(math.pi), atol=1e-15)
    np.testing.assert_allclose(m.parent_pose[4][:2, 2], [0.25, 0.02])
    # laws: spline with ramp, PD torque with a Fourier target, prescribed base heave
    assert isinstance(m.laws[3], Ramp) and isinstance(m.laws[3].law, PeriodicSpline)
    ref = Ramp(PeriodicSpline.from_samples([0.0, 0.3, 0.6], [0.0, 0.2, -0.1], 1.0), 0.5)
    for t in (0.1, 0.45, 0.9):
        np.testing.assert_allclose(evaluate(m.laws[3], t), evaluate(ref, t), rtol=1e-12)
    pd = m.torque_laws[2]
    assert isinstance(pd, PDTracking) and isinstance(pd.target, FourierSeries)
    assert float(pd(0.3, 0.1, 0.0)) == pytest.approx(float(PDTracking(
        FourierSeries(0.0, [0.2, 0.05], [0.0, 0.1], 6.0), 1.0, 0.1)(0.3, 0.1, 0.0)))
    assert m.base_laws[2] == Sinusoid(0.01, 6.0, 0.5, 0.0)
    # shapes: placed polygon, union, wedge
    assert isinstance(s.shapes[1], geo.Placed) and isinstance(s.shapes[2], geo.Union)
    assert isinstance(s.shapes[2].parts[1], geo.Placed) and isinstance(s.shapes[3], geo.Polygon)
    # grid, boundaries, time, solver
    g = s.grid
    assert g.shape == (100, 50) and g.h == 0.01 and g.origin == (-0.25, -0.25) and str(g.dtype) == "float64"
    assert [(a.kind, b.kind) for a, b in g.bcs] == [("inflow", "outflow"), ("noslip", "slip")]
    np.testing.assert_allclose(g.bcs[0][0].velocity, [0.1, 0.0])
    assert (s.dt, s.n_steps, s.chunk, s.period) == (0.001, 500, 25, None)
    assert (s.config.advection, s.config.time_scheme, s.config.mask_shift, s.config.lift_origin) == (
        "upwind", "rk3", 0.5, "surface")
    assert s.body_length == 0.5 and float(s.flow.rho) == 1000.0


THREE_D = """\
name = "fin-3d"
dim = 3
gravity = [0.0, 0.0, -9.81]
[[bodies]]
name = "body"
shape = { type = "ellipsoid", a = 0.05, b = 0.02, c = 0.015 }
density_ratio = 1.0
[[bodies]]
name = "caudal"
parent = "body"
shape = { type = "fin_rays", theta_chord = [-0.6, 0.0, 0.6], chord = [0.02, 0.015, 0.02], amplitude = { type = "polynomial", coeffs = [16.0, -0.4677, 0.0068], degrees = true }, phase = { type = "cosine", a1 = 0.7, a2 = 0.26, w = 3.48 }, omega = 6.28, thickness = 0.002 }
mass = 1e-4
com = [0.01, 0.0, 0.0]
inertia = [[1e-9, 0.0, 0.0], [0.0, 1e-8, 0.0], [0.0, 0.0, 1e-8]]
hinge = { mdh = { alpha = 1.5707963267948966, d = -0.05, q = 0.0, r = 0.01 }, mode = "torque", torque = { type = "sinusoid", amplitude = 1e-4, omega = 6.28 } }
[[bodies]]
name = "plate"
parent = "body"
shape = { type = "extruded", profile = { type = "naca", chord = 0.02, thickness = 0.1 }, thickness = 0.002 }
mass_shape = { type = "box", size = [0.02, 0.002, 0.002] }
density = 1000.0
hinge = { mdh = { d = 0.02 }, mode = "passive", stiffness = 0.01 }
[base]
rx = "fixed"
ry = "fixed"
rz = "fixed"
[fluid]
reynolds = { value = 100.0, velocity = 0.1, length = 0.1 }
density = 1000.0
[domain]
size = [0.2, 0.1, 0.1]
reference_at = [0.1, 0.05, 0.05]
cells_per_length = 80
boundaries = { x = "periodic", y = "slip", z = "slip" }
follow = [true, false, false]
[time]
period = 1.0
periods = 2.0
dt = 0.01
"""


def test_three_d_case_builds_fins_mdh_and_base_modes():
    s = build_setup(load_case(THREE_D))
    m = s.model
    assert m.dim == 3 and m.hinge_mode == ("root", "torque", "passive")
    assert m.base_mode == ("fixed", "fixed", "fixed", "free", "free", "free")
    np.testing.assert_allclose(m.gravity, [0.0, 0.0, -9.81])
    ell = inertia.ellipsoid(0.05, 0.02, 0.015, 1000.0)
    assert float(m.mass[0]) == pytest.approx(ell.mass) and float(m.mass[2]) == pytest.approx(0.02 * 0.002 ** 2 * 1000)
    P, Q = spatial.mdh_pose(math.pi / 2, -0.05, 0.0, 0.01)
    np.testing.assert_allclose(m.parent_pose[1], P, atol=1e-15)
    np.testing.assert_allclose(m.child_pose[1], Q, atol=1e-15)
    assert m.torque_laws[1] == SinusoidTorque(1e-4, 6.28, 0.0, 0.0) and m.torque_laws[2] == ConstantTorque(0.0)
    fin = s.shapes[1]
    assert isinstance(fin, FinRays) and fin.amplitude == RayPolynomial((16.0, -0.4677, 0.0068), True)
    assert fin.phase == RayCosine(0.7, 0.26, 3.48) and fin.axis == "z"
    assert isinstance(s.shapes[2], geo.Extruded)
    assert s.grid.shape == (16, 8, 8) and s.follow == (True, False, False)
    assert float(s.flow.nu) == pytest.approx(1e-4)  # velocity * length / Re
    assert s.n_steps == 200


@pytest.mark.parametrize("text", [TWO_D, THREE_D])
def test_written_case_reads_back_equal(text):
    spec = load_case(text)
    assert load_case(dump_case(spec)) == spec


def test_three_d_errors():
    with pytest.raises(Exception, match=r"bodies\[0\]\.shape\.type = 'ellipse': a 2D shape in a 3D case"):
        load_case(THREE_D.replace('type = "ellipsoid", a = 0.05, b = 0.02, c = 0.015',
                                  'type = "ellipse", length = 0.1, width = 0.02'))
    with pytest.raises(Exception, match=r"bodies\[1\]\.inertia = .*: expected a 3x3 table"):
        load_case(THREE_D, {"bodies[1].inertia": 1e-9})
    with pytest.raises(Exception, match=r"domain\.boundaries\.z: expected for dim = 3"):
        load_case(THREE_D, {"domain.boundaries": {"x": "periodic", "y": "slip"}})


def test_readme_example_case_builds():
    from pathlib import Path

    from finray import coupling

    text = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    block = text.split("## Case files", 1)[1].split("```toml\n", 1)[1].split("```", 1)[0]
    for quick in (False, True):
        s = build_setup(load_case(block, quick=quick))
        assert s.model.base_mode == ("fixed", "fixed", "prescribed") and s.model.hinge_mode[1] == "passive"
        coupling.validate_swimmer(s.model, s.shapes, s.grid, s.state)
