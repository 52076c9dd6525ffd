"""The grid following a body or a self-propelled swimmer (methods.md 4.4, CUP2D's moving frame).

The grid translates with the frame velocity ``U_f``; velocities stay lab-frame, advection uses
``u - U_f`` and the bodies are rasterised at their lab pose minus ``X_f = int U_f dt``.
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from finray import coupling, swimmers
from finray.bodies import geometry as geo
from finray.fluid import flow
from finray.fluid.grid import Grid
from finray.mbd import Body, build_model, inertia, initial_state
from finray.mbd.kinematics import centres_of_mass
from finray.mbd.model import Base
from finray.mbd.motion import MotionLaw
from finray.pytrees import pytree_dataclass


@pytree_dataclass
class _Linear(MotionLaw):
    """``x(t) = rate t``: a body towed at constant velocity."""

    rate: Any

    def __call__(self, t):
        return self.rate * t


def _cylinder(base):
    return build_model([Body("c", inertia.ellipse(0.5, 0.5, 1.0))], [-1], [None], dim=2, base=base)


def _towed(U):
    return Base(modes={"angle": "fixed", "x": "prescribed", "y": "fixed"}, laws={"x": _Linear(U)})


_GRID = Grid((64, 32), 1 / 16, [("periodic",) * 2] * 2, origin=(-1.5, -1.0), dtype=jnp.float64)
_U, _DT, _N = 0.5, 1 / 32, 64  # the body moves h/4 per step, 16 cells in 64 steps


def _run(base, frame_velocity, u0):
    m = _cylinder(base)
    prm = flow.params(_GRID, nu=0.02, frame_velocity=(frame_velocity, 0.0))
    st = flow.initial_state(_GRID, (u0 * jnp.ones(_GRID.face_shape(0)), jnp.zeros(_GRID.face_shape(1))))
    return coupling.run_coupled(coupling.CoupledState(initial_state(m), st), _DT, m, (geo.Circle(0.25),),
                                _GRID, prm, _N)


def test_frame_following_a_towed_body_is_galilean():
    """A cylinder fixed in a uniform stream U (fixed grid) and the same cylinder towed at -U through
    fluid at rest on a grid that follows it (U_f = -U) are one discrete problem: the transport
    velocity u - U_f and the body's grid position agree, so u_lab = u_stream - U and the forces
    agree to round-off (1e-12). Without the frame displacement in the rasterisation the towed body
    would cross 16 cells of the grid."""
    s_a, i_a = _run(Base.fixed(2), 0.0, _U)
    s_b, i_b = _run(_towed(-_U), -_U, 0.0)
    assert abs(float(s_b.mbd.position[0]) + _U * _N * _DT) < 1e-12  # lab position: towed by 1.0
    np.testing.assert_allclose(np.asarray(s_b.frame), [-_U * _N * _DT, 0.0], atol=1e-12)
    np.testing.assert_allclose(np.asarray(s_b.fluid.u[0]), np.asarray(s_a.fluid.u[0]) - _U, atol=1e-12)
    np.testing.assert_allclose(np.asarray(s_b.fluid.u[1]), np.asarray(s_a.fluid.u[1]), atol=1e-12)
    for name in ("pressure", "viscous"):
        a, b = np.asarray(getattr(i_a.forces, name)), np.asarray(getattr(i_b.forces, name))
        np.testing.assert_allclose(b, a, atol=1e-12 * np.abs(a).max())
    np.testing.assert_allclose(np.asarray(i_b.base_force), np.asarray(i_a.base_force), atol=1e-12)
    assert float(i_a.forces.total[-1, 0, 0]) > 0.1  # the stream drags the cylinder downstream


def test_towed_body_in_fixed_and_following_frames_agree():
    """The cylinder towed at -U across a fixed grid against the same tow on a grid that follows it.

    The two differ only by the sub-cell position of the mask on the grid (it moves h/4 per step on
    the fixed grid), so they agree to the discretisation error of a moving mask: the towing force
    (the base constraint force of the momentum projection) within 1% at every step of the second
    half of the run, the mean surface-stress drag within 2%, and the flow around the body (shifted
    by the 16 cells the body crossed) within 4% of U (measured: 0.2%, 0.7%, 1.8%)."""
    s_f, i_f = _run(_towed(-_U), -_U, 0.0)  # grid follows the body
    s_x, i_x = _run(_towed(-_U), 0.0, 0.0)  # fixed grid
    half = slice(_N // 2, None)
    tow_f, tow_x = np.asarray(i_f.base_force)[half, 1], np.asarray(i_x.base_force)[half, 1]
    assert np.all(tow_f < -0.1)  # the fluid resists the tow
    assert np.abs(tow_x / tow_f - 1).max() < 0.01
    drag_f, drag_x = (np.asarray(i.forces.total)[half, 0, 0].mean() for i in (i_f, i_x))
    assert abs(drag_x / drag_f - 1) < 0.02
    shift = -int(round(_U * _N * _DT / _GRID.h))  # the body moved 16 cells towards -x on the fixed grid
    for a in range(2):
        moved = np.roll(np.asarray(s_x.fluid.u[a]), -shift, axis=0)
        assert np.abs(moved - np.asarray(s_f.fluid.u[a])).max() < 0.04 * _U


def test_self_propelled_swimmer_followed_by_the_grid():
    """The three-link swimmer (paper case 1) swimming freely in a periodic box for two periods,
    with a fixed grid and with a grid that follows it along x and y (frame velocity: mean
    centre-of-mass velocity over the last period plus the relaxation of simulate_coupled).

    In the lab both advance by about 0.85 a along x; on the following grid the swimmer stays
    within 0.3 of that distance of where it started (measured 0.18 a: it starts from rest
    and the frame catches up one chunk late), and its lab trajectory agrees with the fixed-grid
    one to 0.02 a (measured 0.004 a: the two differ by the mask's sub-cell position). Changing
    the frame velocity between chunks does not recompile the chunk."""
    model = swimmers.three_link()
    shapes = tuple(geo.Ellipse(1.0, 0.1) for _ in range(3))
    n = 24
    grid = Grid((6 * n, 4 * n), 1 / n, [("periodic",) * 2] * 2, origin=(-3.0, -2.0), dtype=jnp.float64)
    prm = flow.params(grid, nu=1 / 200)
    T = 2 * math.pi
    spp = 200
    com = partial(centres_of_mass, model)
    runs = {}
    for follow in (None, (True, True)):
        before = coupling._run_chunk._cache_size()
        cs, hist = coupling.simulate_coupled(model, shapes, grid, prm, initial_state(model), T / spp, 2 * spp,
                                             chunk=spp // 2, follow=follow, follow_time=T)
        if follow is not None:
            assert coupling._run_chunk._cache_size() == before  # same chunk, new frame velocity: no recompile
        states = jax.tree_util.tree_map(lambda *x: jnp.concatenate(x), *[h.state for h in hist])
        frame = np.concatenate([np.asarray(h.frame) for h in hist])
        runs[follow] = (np.asarray(com(states)), frame, cs)
    (c_fix, f_fix, _), (c_fol, f_fol, cs) = runs[None], runs[(True, True)]
    assert np.all(f_fix == 0)
    advance = c_fix[-1, 0] - c_fix[0, 0]
    assert advance > 0.6  # it swims (about 0.85 a in two periods)
    on_grid = c_fol - f_fol - c_fol[0]
    assert np.abs(on_grid).max() < 0.3 * advance
    assert f_fol[-1, 0] > 0.6 * advance  # the grid went with it
    assert np.abs(c_fol - c_fix).max() < 0.02
    np.testing.assert_allclose(np.asarray(cs.frame), f_fol[-1])


def test_slip_walls_normal_to_a_followed_axis_act_as_fluid_at_rest():
    """A grid that follows a body across slip walls (the shipped pufferfish's frame follows it
    along y and z too): the walls keep their lab-frame value ``u . n = 0`` while they move with
    the grid, so they act as fluid at rest at a fixed distance from the body, not as walls the
    body approaches. A cylinder towed diagonally at U in a 16 D x 16 D box, the grid following it
    along x and y, against the same tow across a fixed grid (2 D of travel, Re = U D / nu = 25,
    D/8). In a periodic box the two differ only by the mask's sub-cell motion; with slip walls
    they differ by the same amount, so the moving walls add nothing: the ratio of the towing
    forces (second half of the run) is the periodic box's within 0.5% (measured 0.9837 against
    0.9856), and the two towing forces agree within 2.5% (1.6%)."""
    n, width, U = 8, 16.0, 0.5
    dt = 1 / (4 * U * n)
    steps = int(round(2.0 / (U * dt)))
    c = U / math.sqrt(2.0)
    modes = {"angle": "fixed", "x": "prescribed", "y": "prescribed"}
    m = _cylinder(Base(modes=modes, laws={"x": _Linear(-c), "y": _Linear(-c)}))

    def tow(kind, frame):
        grid = Grid((int(width * n),) * 2, 1 / n, [(kind, kind)] * 2, origin=(-width / 2,) * 2, dtype=jnp.float64)
        st = flow.initial_state(grid, tuple(jnp.zeros(grid.face_shape(a)) for a in range(2)))
        _, info = coupling.run_coupled(coupling.CoupledState(initial_state(m), st), dt, m, (geo.Circle(0.5),), grid,
                                       flow.params(grid, nu=0.02, frame_velocity=frame), steps)
        f = np.asarray(info.base_force)[steps // 2:, 1:]
        assert np.all(f < -0.1)  # the fluid resists the tow, along both axes
        return np.hypot(f[:, 0], f[:, 1]).mean()

    ratio = {kind: tow(kind, (-c, -c)) / tow(kind, (0.0, 0.0)) for kind in ("periodic", "slip")}
    assert abs(ratio["slip"] / ratio["periodic"] - 1) < 0.005, ratio
    assert abs(ratio["slip"] - 1) < 0.025, ratio
