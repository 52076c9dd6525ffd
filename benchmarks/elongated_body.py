"""The reduced-order fluid (``finray.elongated``) against Lighthill's theory, and an eel in it.

Prints three tables:

1. A chain of ``n`` links towed at half the phase speed of a small lateral wave
   ``h = A sin^2(pi x / 2L) sin(k x - omega t)`` (A = 0.01 L, one wavelength on the body,
   round sections of depth 0.1 L): the mean thrust, the body's lateral work, the wake
   energy and the Froude efficiency over Lighthill's small-amplitude values
   (``methods.md`` 5.1: ``1/2 m [<h_t^2> - U^2 <h_x^2>]``, ``m U <h_t w>``,
   ``1/2 m U <w^2>``, ``(1 + U/c)/2``).
2. The same chain free to surge, with tangential skin friction: its mean speed over
   the last period against the speed where Lighthill's thrust meets the friction.
3. Carling's eel (paper case 2: its 8 links and gait, ``finray.swimmers.carling_eel``)
   swimming free in the plane in this fluid as a neutrally buoyant 3D eel of round
   sections, Carling's width as their diameter (``with_section_masses``): reactive forces
   alone, then with normal drag ``C_n = 1``, then also Blasius' laminar friction
   ``C_t = 1.328 / sqrt(Re)`` at the wave speed: its mean speed per period, in wave speeds. This is a
   slender 3D body, not the 2D flow Carling computed (0.77 of the wave speed): the two
   are not to be compared, the table shows what the reduced model costs and gives.

Run: ``python benchmarks/elongated_body.py [--links 8,16,32,64] [--periods 15]``.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "elongated"))

from finray import elongated, swimmers  # noqa: E402
from finray.mbd import initial_state  # noqa: E402
from finray.mbd.kinematics import forward_kinematics, world_twists  # noqa: E402
from finray.mbd.model import Base  # noqa: E402
from finray.mbd.state import impose_prescribed  # noqa: E402


def towed(n: int):
    import test_elongated_body as T  # the chain and its wave, as the tests build them

    c = T.OMEGA / T.K
    U = 0.5 * c
    mean_fx, mean_p = T._towed_means(n, U)
    m = T.RHO * math.pi * T.DEPTH**2 / 4
    hx2 = 0.5 * (T.A * T.K) ** 2
    p_body = mean_p - mean_fx * U
    return (-mean_fx / (0.5 * m * (c * c - U * U) * hx2), p_body / (m * U * c * (c - U) * hx2),
            mean_p / (0.5 * m * U * (c - U) ** 2 * hx2), -mean_fx * U / p_body / (0.5 * (1 + U / c)))


def free_surge(n: int, c_t: float = 4e-4, periods: int = 6):
    import test_elongated_body as T

    model, body = T.wave_chain(Base(modes={"x": "free", "y": "fixed", "angle": "prescribed"}), density=0.02,
                               c_t=c_t, n=n)
    steps = 100
    _, recs = elongated.swim(model, body, initial_state(model), 1.0 / steps, n_outputs=periods * 20,
                             steps_per_output=5)
    x = np.asarray(recs.state.position)[:, 0]
    speed = -(x[-1] - x[-21]) / 1.0
    m = T.RHO * math.pi * T.DEPTH**2 / 4
    hx2 = 0.5 * (T.A * T.K) ** 2
    drag = 0.5 * T.RHO * c_t * float(body.perimeter[0, 0]) * T.L
    return speed, (T.OMEGA / T.K) * math.sqrt(0.5 * m * hx2 / (0.5 * m * hx2 + drag))


def carling_eel(periods: int, steps_per_period: int = 300):
    length, period, nu, rho = 0.08, 1.2, 1e-6, 1000.0
    model = swimmers.carling_eel(length=length, period=period, ramp=period)
    ds = length / 8

    def width(s):  # eq. 18
        return 0.0064 - 0.0048 * (3.0 - 2.0 * s / length) * (s / length) ** 2

    wave = length / period
    c_t = 1.328 / math.sqrt(wave * length / nu)  # Blasius at the wave speed's Reynolds number
    rows = {}
    for label, c_n, c_tt in (("reactive only", 0.0, 0.0), ("with C_n = 1", 1.0, 0.0),
                             (f"with C_n = 1, C_t = {c_t:.4f}", 1.0, c_t)):
        body = elongated.elongated_body(model, [(f"S{j}", 0.0, ds) for j in range(8)], width, rho=rho,
                                        c_n=c_n, c_t=c_tt)
        eel = elongated.with_section_masses(model, body, rho)  # neutrally buoyant round sections
        dt = period / steps_per_period
        wall = time.perf_counter()
        _, recs = elongated.swim(eel, body, initial_state(eel), dt, n_outputs=periods * 10,
                                 steps_per_output=steps_per_period // 10)
        com = np.asarray(recs.com)
        wall = time.perf_counter() - wall
        rows[label] = ([-(com[k + 10, 0] - com[k, 0]) / period / wave for k in range(0, periods * 10, 10)], wall)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--links", default="8,16,32,64")
    ap.add_argument("--periods", type=int, default=15)
    args = ap.parse_args(argv)
    try:
        links = [int(v) for v in args.links.split(",")]
    except ValueError:
        ap.error(f"--links takes whole numbers of links separated by commas, got {args.links!r}")
    if any(n < 2 for n in links):
        ap.error(f"--links: a chain needs at least 2 links, got {args.links!r}")
    if args.periods < 1:
        ap.error(f"--periods must be at least 1, got {args.periods}")
    print(f"# finray elongated-body benchmark on {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores, jax {jax.__version__} on {jax.devices()[0].platform}")
    print("\n1. towed at U = c/2, over Lighthill's small-amplitude values")
    print("| links | thrust | lateral work | wake energy | Froude efficiency |")
    print("|---|---|---|---|---|")
    for n in links:
        r = towed(n)
        print(f"| {n} | " + " | ".join(f"{v:.4f}" for v in r) + " |")
    print("\n2. free to surge, with skin friction: mean speed over the 6th period")
    print("| links | speed / c | balance / c | ratio |")
    print("|---|---|---|---|")
    for n in links[:2]:
        s, b = free_surge(n)
        print(f"| {n} | {s:.4f} | {b:.4f} | {s / b:.4f} |")
    print(f"\n3. Carling's eel as a slender 3D eel, free in the plane, {args.periods} periods at T/300")
    rows = carling_eel(args.periods)
    shown = [k for k in range(args.periods) if k in (0, 1, 2, 4) or (k + 1) % 5 == 0]
    print("| speed / wave speed, period | " + " | ".join(str(k + 1) for k in shown) + " | wall time |")
    print("|---|" + "---|" * (len(shown) + 1))
    for label, (per, wall) in rows.items():
        print(f"| {label} | " + " | ".join(f"{per[k]:.3f}" for k in shown) + f" | {wall:.1f} s |")
    print("(wall times include compilation)")


if __name__ == "__main__":
    main()
