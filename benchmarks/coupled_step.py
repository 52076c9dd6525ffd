"""Cost of one coupled step (masks + fluid + momentum projection + MBD) against the bare
fluid step on the same grid, in 2D and 3D.

2D: a 10-body chain of tapered capsules (an eel of 10 segments, prescribed midline wave)
on 512 x 256 cells (2 L x 1 L at L/256), and the same eel on the proportions of the shipped
``carling-eel`` domain, 8 L x 4 L at L/128 (1024 x 512 cells), where its windows cover a
realistic share of the grid; 3D: the same 10-body eel made of ellipsoidal segments of round
cross-section on 192 x 64 x 48 cells (3 L x 1 L x 0.75 L at L/64; its windows hold 16% of the
cells) and on the proportions of the shipped ``pufferfish`` domain, 4 L x 2 L x 2 L at L/64
(256 x 128 x 128 cells; its windows hold 2.2% of them), and an ellipsoidal body with a
deforming caudal fin on 96 x 48 x 48 cells (two bodies whose windows together hold as many
cells as the grid). Times are the best of a few
repeats of a jit-compiled ``lax.scan`` chunk, divided by the number of steps; the two are timed
alternately, so that a machine shared with other work loads both alike, and the ratio is also
given pair by pair (median and range), which a load that changes between pairs disturbs less
than the ratio of the best times. Each body is
evaluated in a window of static size around it (``finray.bodies.window``); the window size
and the static interface band are printed, and the compiled memory of each chunk per cell
(deterministic, unlike the times on a shared machine).
Run: ``python benchmarks/coupled_step.py [--quick]``.
Aim (issue 4): coupled step at most 1.3x the bare fluid step for a 10-body swimmer.

``--profile`` adds, for each set-up, the op time per step of the two compiled chunks by stage
(fluid, masks and windows, coupling sums, multibody, surface forces) and the finray functions
whose operations take most of the coupled chunk's time (the 12 largest, ``--top N`` for N of
them; ``benchmarks/_profile.py``: the XLA
operations of a ``jax.profiler`` trace attributed to the source that made them; operations run
side by side on several cores are summed, so the totals can exceed the wall time).

``--case NAME [--set key=value ...]`` compares instead on a shipped case's own grid, bodies,
boundary conditions and step options (its default resolution unless ``--set`` says
otherwise, e.g. ``--case pufferfish``): there the windows cover a smaller part of the grid
than in the two set-ups above.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys

import jax
import jax.numpy as jnp

import finray
from finray import coupling
from finray.bodies import geometry as geo
from finray.bodies import window as win
from finray.bodies.deform import FinRays, RayPolynomial
from finray.fluid import flow
from finray.fluid.grid import Grid
from finray.fluid.validation import best_time, compiled_bytes
from finray.mbd import Body, Hinge, build_model, inertia, initial_state
from finray.mbd.motion import MidlineHingeAngle

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _profile import ProfileUnavailable, op_time_by_source  # noqa: E402


def eel10(dim=2):
    """The 10-body eel: a chain of segments with a prescribed midline wave, the hinges bending it
    about z. 2D: tapered capsules, width ``0.08 - 0.06 s^2``. 3D: ellipsoids of round
    cross-section, width ``0.12 - 0.08 s^2`` at each segment's middle (twice the 2D width at the
    tail, so that it stays two cells thick), each centred on its segment and reaching 15% of a
    segment beyond each hinge."""
    L, n = 1.0, 10
    ds = L / n

    def segment(i):
        if dim == 2:
            w = lambda s: 0.08 - 0.06 * (s / L) ** 2  # noqa: E731
            r0, r1 = w(i * ds) / 2, w((i + 1) * ds) / 2
            return inertia.trapezoid_segment(ds, 2 * r0, 2 * r1, 1.0), geo.TaperedCapsule(ds, r0, r1)
        r, a = (0.12 - 0.08 * ((i + 0.5) * ds / L) ** 2) / 2, 0.65 * ds
        e, mid = inertia.ellipsoid(a, r, r, 1.0), [ds / 2, 0.0, 0.0]
        shape = geo.Placed(geo.Ellipsoid(a, r, r), jnp.eye(3), jnp.array(mid))
        return inertia.direct(e.mass, mid, e.inertia, e.volume), shape

    parts = [segment(i) for i in range(n)]
    hinges = [None] + [Hinge.at([ds] + [0.0] * (dim - 1), mode="prescribed",
                                law=MidlineHingeAngle(s=i * ds, ds=ds, length=L, period=1.0)) for i in range(1, n)]
    bodies = [Body(f"S{i}", m) for i, (m, _) in enumerate(parts)]
    return build_model(bodies, list(range(-1, n - 1)), hinges, dim=dim), tuple(sh for _, sh in parts)


def fin3d():
    deg = math.pi / 180
    fin = FinRays(jnp.array([-37.5, 37.5]) * deg, jnp.array([0.35, 0.35]),
                  RayPolynomial((16.0, -0.4677, 0.0068), degrees=True), RayPolynomial((0.0,)), 2 * math.pi, 0.06)
    model = build_model([Body("body", inertia.ellipsoid(0.5, 0.15, 0.12, 1.0)), Body("caudal", inertia.box(.3, .1, .4, 1.))],
                        [-1, 0], [None, Hinge.at([-0.5, 0.0, 0.0], angle=math.pi, mode="fixed")], dim=3)
    return model, (geo.Ellipsoid(0.5, 0.15, 0.12), fin)


def best_pair(f, g, repeats=5):
    """Best times of ``f`` and ``g``, run alternately, and the ratio ``f/g`` of each pair."""
    jax.block_until_ready(f())
    jax.block_until_ready(g())
    tf = tg = math.inf
    ratios = []
    for _ in range(repeats):
        a, b = best_time(f, 1), best_time(g, 1)
        tf, tg = min(tf, a), min(tg, b)
        ratios.append(a / b)
    return tf, tg, ratios


def compare(label, model, shapes, grid, steps, dt, prm=None, state=None, config=flow.StepConfig(), repeats=5,
            symmetry=(), profile=False, top=12):
    prm = flow.params(grid, nu=1e-3) if prm is None else prm
    fs = flow.initial_state(grid)
    cs = coupling.CoupledState(initial_state(model) if state is None else state, fs)
    plan = win.plan_windows(grid, shapes, lift=config.lift, names=model.names, symmetry=symmetry)
    if cs.frame is None:
        cs = cs._replace(frame=jnp.zeros((grid.ndim,)))
    rho = coupling.density_ratios(model)
    # each chunk compiled once: timed, and its buffers counted (compiled_bytes)
    coupled = coupling._run_chunk.lower(cs, dt, model, shapes, grid, prm, steps, config, rho, plan).compile()
    bare = flow.run_chunk.lower(fs, dt, grid, prm, steps, None, config).compile()
    # both are timed from a running state: in float32 each projection is warm-started from the
    # last pressure, and a state at rest (zero pressure) would take the start-up refinement solve
    cs = coupled(cs, dt, model, shapes, grid, prm, rho)[0]
    fs = cs.fluid
    t_c, t_f, ratios = best_pair(lambda: coupled(cs, dt, model, shapes, grid, prm, rho),
                                 lambda: bare(fs, dt, grid, prm, None)[0].u, repeats)
    nc = grid.ncells
    mem_c, mem_f = compiled_bytes(coupled), compiled_bytes(bare)
    r = sorted(ratios)
    median = 0.5 * (r[(len(r) - 1) // 2] + r[len(r) // 2])
    print(f"{label}: windows of {' x '.join(map(str, plan.size))} cells, band {plan.band} cells per body")
    print(f"{label}: {grid.shape} = {nc:,} cells, {model.n_bodies} bodies: coupled {t_c / steps * 1e3:.2f} ms/step "
          f"({t_c / steps / nc * 1e9:.0f} ns/cell/step), bare fluid {t_f / steps * 1e3:.2f} ms/step "
          f"({t_f / steps / nc * 1e9:.0f} ns/cell/step); ratio {t_c / t_f:.2f}x "
          f"(of the best times; pair by pair, median {median:.2f}x, {r[0]:.2f}-{r[-1]:.2f}x over {len(r)} pairs)")
    if mem_c is not None and mem_f is not None:
        print(f"{label}: compiled memory of a {steps}-step chunk (temporaries + arguments + outputs), coupled "
              f"{mem_c / nc:.1f} B/cell, bare fluid {mem_f / nc:.1f} B/cell")
    if profile:
        show_profile(label, (coupled, lambda: coupled(cs, dt, model, shapes, grid, prm, rho)),
                     (bare, lambda: bare(fs, dt, grid, prm, None)[0].u), steps, top)


def show_profile(label, coupled, bare, steps, top=12):
    """Op time per step by stage of the coupled and the bare chunk, each ``(compiled, run)``, and
    the coupled chunk's largest finray functions (``_profile.op_time_by_source``)."""
    try:
        pc, pb = op_time_by_source(*coupled, steps), op_time_by_source(*bare, steps)
    except ProfileUnavailable as e:
        print(f"{label}: no profile ({e})")
        return
    (fc, sc), (fb, sb) = pc, pb
    print(f"{label}: op time per step by stage, ms (coupled / bare)")
    for stage in sorted(set(sc) | set(sb), key=lambda k: -sc.get(k, 0.0)):
        print(f"    {stage:48s} {sc.get(stage, 0.0) * 1e3:7.2f} / {sb.get(stage, 0.0) * 1e3:7.2f}")
    print(f"    {'all':48s} {sum(sc.values()) * 1e3:7.2f} / {sum(sb.values()) * 1e3:7.2f}")
    print(f"{label}: the coupled chunk's largest finray functions, ms per step (bare chunk beside)")
    for frame, t in fc.most_common(top):
        print(f"    {str(frame):64s} {t * 1e3:7.2f} / {fb.get(frame, 0.0) * 1e3:7.2f}")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true")
    p.add_argument("--case", help="a shipped coupled case, compared on its own grid")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a case parameter")
    p.add_argument("--steps", type=int, default=5, help="steps per timed chunk with --case")
    p.add_argument("--repeats", type=int, default=5, help="timed pairs (coupled, bare) per set-up")
    p.add_argument("--profile", action="store_true", help="op time by stage and function (jax.profiler)")
    p.add_argument("--top", type=int, default=12, help="finray functions listed by --profile")
    a = p.parse_args(argv)
    if a.repeats < 1:
        p.error(f"--repeats must be at least 1, got {a.repeats}")
    if a.top < 1:
        p.error(f"--top must be at least 1, got {a.top}")
    print(f"finray {finray.__version__}, jax {jax.__version__}, {jax.devices()[0].device_kind}, "
          f"{platform.machine()}, {os.cpu_count()} cores; float32 fluid")
    if a.case:
        from finray import cases

        from finray.errors import FinrayError

        bad = [kv for kv in a.set if "=" not in kv]
        if bad:
            p.error(f"--set expects KEY=VALUE, got {bad[0]!r}")
        try:
            st = cases.get_case(a.case).build(quick=a.quick, overrides=dict(kv.split("=", 1) for kv in a.set))
        except FinrayError as e:
            p.error(str(e))
        if st is None:
            p.error(f"case {a.case!r} is not a coupled case")
        print(f"case {a.case}: {st.config.time_scheme}, dt = {st.dt:g}")
        compare(a.case, st.model, st.shapes, st.grid, a.steps, st.dt, st.flow, st.state, st.config, a.repeats,
                st.symmetry, a.profile, a.top)
        return
    s = 2 if a.quick else 1
    m, sh = eel10()
    g2 = Grid((512 // s, 256 // s), 2 * s / 512, [("periodic",) * 2] * 2, origin=(-0.8, -0.5))
    compare("2D eel", m, sh, g2, 10, 1e-3, repeats=a.repeats, profile=a.profile, top=a.top)
    g2w = Grid((1024 // s, 512 // s), 8 * s / 1024, [("periodic",) * 2] * 2, origin=(-3.0, -2.0))
    compare("2D eel, 8 L x 4 L", m, sh, g2w, 10, 1e-3, repeats=a.repeats, profile=a.profile, top=a.top)
    m3e, sh3e = eel10(dim=3)
    g3e = Grid((192 // s, 64 // s, 48 // s), 3 * s / 192, [("periodic",) * 2] * 3, origin=(-1.0, -0.5, -0.375))
    compare("3D eel, 3 L x 1 L x 0.75 L", m3e, sh3e, g3e, 5, 1e-3, repeats=a.repeats, profile=a.profile, top=a.top)
    g3w = Grid((256 // s, 128 // s, 128 // s), 4 * s / 256, [("periodic",) * 2] * 3, origin=(-1.5, -1.0, -1.0))
    compare("3D eel, 4 L x 2 L x 2 L", m3e, sh3e, g3w, 5, 1e-3, repeats=a.repeats, profile=a.profile, top=a.top)
    m3, sh3 = fin3d()
    g3 = Grid((96 // s, 48 // s, 48 // s), 2.4 * s / 96, [("periodic",) * 2] * 3, origin=(-1.6, -0.6, -0.6))
    compare("3D fin", m3, sh3, g3, 5, 1e-3, repeats=a.repeats, profile=a.profile, top=a.top)


if __name__ == "__main__":
    main()
