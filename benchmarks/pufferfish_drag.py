"""The pufferfish towed at a given speed: its drag with the fins held flat, its net force with them beating.

A self-propelled fish swims where the fins' thrust equals the drag. This benchmark measures
the drag alone: the shipped ``pufferfish`` case (paper case 4) with every base degree of
freedom fixed, the fins' ray amplitudes set to zero (each fin flat in its rest plane), in a
uniform stream ``U`` entering at the head (``x`` low face) of a 2 L x 1.2 L x 1.2 L domain,
the body's centre 0.07 m behind the inflow face, fins ``--fin-cells`` cells thick (the shipped
case's rule), ``dt`` at a Courant number of 0.3 on ``U``. The force on each body is averaged
over the second half of a run of ``--transits`` body lengths ``L / U``; it is given on both
routes of ``docs/power.md``: the surface stress (pressure + viscous) and the momentum
exchange (the force the coupled dynamics feels, which sets the self-propelled speed).

With ``--beat`` the fins beat as shipped instead (eqs. 27-29; ``dt`` at most the shipped T/500
scaled with ``h``, the run rounded up to whole periods, means over the last half of them): the
total is then the net force, drag minus thrust, at that towing speed. A free fish swimming
steadily at that speed would feel none.

References printed beside the totals:

* the drag the paper's swimmer overcomes at its 1.71 BL/s: in steady swimming the fins' mean
  thrust equals the drag, and the paper gives the fins' output power ``P_out = F_prop u_x``
  = 0.8 mW at ``u_x`` = 1.71 L/s (eqs. 32-33), so ``F_prop = P_out / u_x`` = 4.25 mN;
* a laminar skin-friction estimate, Blasius' mean friction coefficient of a flat plate
  ``1.328 / sqrt(Re_l)`` (Schlichting, Boundary-Layer Theory, ch. 7) on each wetted surface: the
  ellipsoid's area (Thomsen's approximation, p = 1.6) with ``l`` its length, and both sides of
  each fin (the fan area ``1/2 int c(theta)^2 dtheta`` of its rays) with ``l`` its mean chord.
  It leaves out pressure (form) drag and the thickness of the fins' edges, so it is a low
  estimate of the whole drag.

Run: ``python benchmarks/pufferfish_drag.py [--h 0.0025] [--bl-per-s 1.71,0.26] [--transits 5]
[--beat [--steps-per-period 500]] [--set KEY=VALUE ...]`` (h = 2.5 mm, one speed, flat fins: about
3 min on 2 CPU cores; h = 1.25 mm about seven times that; ``--beat`` takes more steps, each dearer:
7 periods at T/500 took 411 s at h = 2.5 mm and 2167 s at 1.25 mm). ``--set`` tows a variant of the
fish, e.g. ``--set 'bodies[1].shape.chord=[0.03,0.04,0.03]'`` (the dorsal fin's rays 5/3 longer).
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from finray.bodies.deform import FinRays
from finray.casefile import load_case, load_setup, shipped_case_text
from finray.casefile.build import build_shape
from finray.casefile.load import parse_overrides
from finray.cases.pufferfish import FINS, PAPER_BL_PER_S, PAPER_POWER_OUT, _cross_section
from finray.errors import FinrayError
from finray.power import momentum_exchange_force
from finray.report import read_run_folder
from finray.runner import run_setup

BODIES = ("body",) + FINS


def towed_overrides(speed: float, h: float, fin_cells: float, transits: float, length: float,
                    beat_period: float | None = None, beat_dt: float | None = None) -> dict:
    """Case-file overrides of the shipped pufferfish that tow it at ``speed`` with flat fins, or with
    the fins beating as shipped (``beat_period``: the gait period; the run then lasts whole periods
    and ``dt`` is at most ``beat_dt``)."""
    dt = 0.3 * h / speed
    duration = transits * length / speed
    if beat_period is not None:
        dt = min(dt, beat_dt)
        duration = math.ceil(duration / beat_period) * beat_period
    ov = {"domain.h": h, "domain.size": [2 * length, 0.13, 0.13], "domain.reference_at": [0.07, 0.065, 0.065],
          "domain.follow": [False, False, False],
          "domain.boundaries": {"x": [{"kind": "inflow", "velocity": [speed, 0.0, 0.0]}, "outflow"],
                                "y": "slip", "z": "slip"},
          "base": {k: "fixed" for k in ("x", "y", "z", "rx", "ry", "rz")},
          "time": {"duration": duration, "dt": dt, "chunk": 50}, "output.snapshots": 0}
    for i in (1, 2, 3):
        if beat_period is None:
            ov[f"bodies[{i}].shape.amplitude"] = {"type": "polynomial", "coeffs": [0.0]}
        ov[f"bodies[{i}].shape.thickness"] = fin_cells * h
    return ov


def _thomsen_area(a: float, b: float, c: float, p: float = 1.6) -> float:
    return 4 * math.pi * (((a * b) ** p + (a * c) ** p + (b * c) ** p) / 3) ** (1 / p)


def friction_estimate(spec, speed: float, nu: float, rho: float) -> tuple[float, dict]:
    """Laminar flat-plate friction drag (N) of the body and fins, and the wetted areas (m^2)."""
    q = 0.5 * rho * speed ** 2
    body = spec.bodies[0].shape
    areas, total = {}, 0.0
    A = _thomsen_area(body.a, body.b, body.c)
    areas["body"] = A
    total += 1.328 / math.sqrt(speed * 2 * body.a / nu) * q * A
    for b in spec.bodies[1:]:
        s = b.shape
        th = np.linspace(s.theta_chord[0], s.theta_chord[-1], 401)
        c = np.interp(th, s.theta_chord, s.chord)
        A = 2 * 0.5 * float(np.trapezoid(c ** 2, th))  # both sides of the fan
        areas[b.name] = A
        total += 1.328 / math.sqrt(speed * float(np.mean(c)) / nu) * q * A
    return total, areas


def tip_wave_speed(fin: FinRays) -> tuple[float, float, float]:
    """Streamwise speed of the travelling wave along the tips of a fin hinged along its x axis
    (dorsal, anal): the tip of ray ``theta`` lies at ``x = c(theta) cos(theta)``, its phase is
    ``psi(theta)``, so the wave runs at ``omega / |dpsi/dx|``. Returns (lowest, highest, mean over
    the tips' span ``omega dx / dpsi``) in m/s. An undulating fin gives thrust only while the
    flow past it is slower than its wave (Lighthill 1960, elongated-body theory)."""
    th = np.linspace(fin.theta_chord[0], fin.theta_chord[-1], 1401)
    x = np.interp(th, fin.theta_chord, fin.chord) * np.cos(th)
    psi = np.asarray(fin.phase(th))
    w = abs(float(fin.omega))
    v = w / np.abs(np.gradient(psi, x))
    return float(v.min()), float(v.max()), float(abs(w * (x[-1] - x[0]) / (psi[-1] - psi[0])))


def crossflow_drag(fin: FinRays, speed: float, rho: float, period: float, c_n: float = 2.0) -> float:
    """Quasi-steady cross-flow estimate of a beating fin's mean streamwise drag (N) when towed at
    ``speed``: each element of the deformed mid-surface a flat plate with the normal force
    ``1/2 rho C_N |w_n| w_n n dA`` (``w`` the stream relative to the element, ``w_n = w . n``; ``C_N``
    = 2, a plate broadside to the flow), over 40 phases of a period. The fin frames of the shipped
    case point their x axis to the head, so the stream is ``-speed`` along it. A twisted sheet
    turns its normal towards the stream; this is the pressure drag such a sheet would have without
    any interaction between its elements or with the wake."""
    tc, cc = np.asarray(fin.theta_chord), np.asarray(fin.chord)
    nth, nr = 400, 60
    th = np.linspace(tc[0], tc[-1], nth)
    u = (np.arange(nr) + 0.5) / nr
    TH, UU = np.meshgrid(th, u, indexing="ij")
    chord = np.interp(TH, tc, cc)
    grid = (jnp.asarray(UU * chord), jnp.asarray(TH))
    jac = jax.jit(jax.vmap(jax.vmap(jax.jacfwd(fin.material_point, argnums=(0, 1, 2)), in_axes=(0, 0, None)),
                           in_axes=(0, 0, None)))
    drag = []
    for t in np.linspace(0.0, period, 40, endpoint=False):
        d_rho, d_theta, vel = (np.asarray(x) for x in jac(*grid, t))
        normal = np.cross(d_rho, d_theta)
        size = np.linalg.norm(normal, axis=-1)
        area = size * (chord / nr) * (th[1] - th[0])
        n = normal / size[..., None]
        wn = np.sum((np.array([-speed, 0.0, 0.0]) - vel) * n, axis=-1)
        drag.append(-np.sum(0.5 * rho * c_n * wn * np.abs(wn) * area * n[..., 0]))  # + along -x_fin
    return float(np.mean(drag))


def mean_forces(out: Path, period: float | None = None) -> dict:
    """Mean x force per body over the run's second half (with ``period``: its last half of whole
    periods, at least one): (surface stress, its viscous part, momentum exchange)."""
    tab = read_run_folder(out).table
    t = tab["t"]
    # with a period: the last half of the whole periods, at least the last one
    start = 0.5 * t[-1] if period is None else t[-1] - max(1, math.floor(0.5 * t[-1] / period + 1e-9)) * period
    m = t > start + 1e-12
    res = {}
    for b in BODIES:
        fs = tab[f"Fp_x_{b}"] + tab[f"Fv_x_{b}"]
        res[b] = (float(fs[m].mean()), float(tab[f"Fv_x_{b}"][m].mean()),
                  float(momentum_exchange_force(tab, b, "x")[m].mean()))
    return res


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--h", type=float, default=0.0025, help="grid spacing (m); the shipped case: 0.0025")
    p.add_argument("--bl-per-s", default=f"{PAPER_BL_PER_S}", help="towing speeds in body lengths per second")
    p.add_argument("--fin-cells", type=float, default=2.0, help="fin thickness in cells (shipped: 2)")
    p.add_argument("--transits", type=float, default=5.0, help="run length in body lengths L/U")
    p.add_argument("--beat", action="store_true", help="the fins beat as shipped (the net force: thrust - drag)")
    p.add_argument("--steps-per-period", type=int, default=None,
                   help="with --beat: dt = T / N at any h (default: the shipped T/500 scaled with h)")
    p.add_argument("--keep", default=None, help="folder to keep the run folders in")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a case-file field of the fish (e.g. its fins' ray lengths), as finray run --set; "
                        "the towing set-up (domain, base modes, time, fin thickness) stays the benchmark's")
    a = p.parse_args(argv)
    if a.steps_per_period is not None and (not a.beat or a.steps_per_period < 1):
        p.error(f"--steps-per-period needs --beat and a positive count, got {a.steps_per_period}"
                + ("" if a.beat else " without --beat"))
    try:
        speeds = [float(x) for x in a.bl_per_s.split(",")]
    except ValueError:
        p.error(f"--bl-per-s expects comma-separated numbers, got {a.bl_per_s!r}")
    for name, v in (("--h", a.h), ("--transits", a.transits)) + tuple(("--bl-per-s", x) for x in speeds):
        if not (math.isfinite(v) and v > 0):
            p.error(f"{name} must be positive, got {v:g}")
    if not a.fin_cells >= 2:
        p.error(f"--fin-cells must be at least 2 (the thinnest fin the grid represents), got {a.fin_cells:g}")
    text = shipped_case_text("pufferfish")
    try:
        extra = parse_overrides(a.set)
        spec = load_case(text, extra, label="pufferfish")
    except FinrayError as exc:
        p.error(str(exc))
    L, rho, nu = spec.length, spec.fluid.density, spec.fluid.kinematic_viscosity
    if extra:
        print("case fields set: " + ", ".join(f"{k} = {v}" for k, v in extra.items()))
    print(f"pufferfish towed with {'beating' if a.beat else 'flat'} fins, h = {a.h * 1e3:g} mm, fins {a.fin_cells:g} cells "
          f"({a.fin_cells * a.h * 1e3:g} mm) thick; jax {jax.__version__}, {jax.devices()[0].device_kind}, "
          f"{platform.machine()}, {os.cpu_count()} cores")
    f_paper = PAPER_POWER_OUT / (PAPER_BL_PER_S * L)
    for fin in spec.bodies[1:]:
        if fin.shape.axis == "x":
            lo, hi, mean = tip_wave_speed(build_shape(fin.shape))
            print(f"  {fin.name}: the wave along its ray tips runs at {lo:.3f}-{hi:.3f} m/s, {mean:.3f} m/s "
                  f"over their span ({mean / L:.2f} BL/s; the paper's swimmer: {PAPER_BL_PER_S} BL/s)")
    # with --beat: the shipped T / N scaled with h, or T / --steps-per-period at any h
    beat_dt = (spec.time.period / spec.time.steps_per_period * a.h / spec.domain.h if a.steps_per_period is None
               else spec.time.period / a.steps_per_period)
    for bl in speeds:
        U = bl * L
        T = spec.time.period if a.beat else None
        ov = towed_overrides(U, a.h, a.fin_cells, a.transits, L, T, beat_dt)
        setup = load_setup(text, {**extra, **ov}, label="pufferfish, towed")
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(a.keep) / f"towed_{bl:g}" if a.keep else Path(tmp) / "run"
            run_setup(setup, out, progress=False, checkpoint_every=1000, checkpoint_seconds=1e9)
            f = mean_forces(out, T)
        wall = time.perf_counter() - t0
        fric, _ = friction_estimate(spec, U, nu, rho)
        q = 0.5 * rho * U ** 2 * _cross_section()
        print(f"\nU = {bl:g} BL/s = {U * 1e3:.1f} mm/s (Re = U L / nu = {U * L / nu:.0f}), {wall:.0f} s wall")
        print(f"  mean x force (mN; + drag), {setup.n_steps} steps of {setup.dt:.3g} s: surface stress "
              "(viscous part) / momentum exchange")
        for b, (fs, fv, fm) in f.items():
            print(f"    {b:7s} {fs * 1e3:+8.3f} ({fv * 1e3:+7.3f}) / {fm * 1e3:+8.3f}")
        ts, tm = sum(x[0] for x in f.values()), sum(x[2] for x in f.values())
        print(f"    total   {ts * 1e3:+8.3f}           / {tm * 1e3:+8.3f}   "
              f"(C_d on the largest cross-section {ts / q:.3f} / {tm / q:.3f})")
        print(f"  laminar skin-friction estimate (Blasius, wetted areas): {fric * 1e3:.3f} mN")
        if a.beat:
            cf = {b.name: crossflow_drag(build_shape(b.shape), U, rho, spec.time.period) for b in spec.bodies[1:]}
            print("  quasi-steady cross-flow drag of the beating fins (each element a plate, C_N = 2), mN: "
                  + ", ".join(f"{k} {v * 1e3:+.2f}" for k, v in cf.items()))
        if abs(bl - PAPER_BL_PER_S) < 1e-9 and a.beat:
            print("  the paper's swimmer swims steadily at this speed: its net force is zero")
        elif abs(bl - PAPER_BL_PER_S) < 1e-9:
            print(f"  the paper's swimmer at this speed overcomes F_prop = P_out / u_x = {f_paper * 1e3:.2f} mN "
                  f"(eqs. 32-33): the momentum-route drag here is {tm / f_paper:.1f} times that")


if __name__ == "__main__":
    main()
