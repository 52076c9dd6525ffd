"""How the Carling eel's speed depends on its gait and on the Reynolds number, by differentiating the run.

finray's eel converges to about 0.50 of the wave speed l/T (docs/coupling.md), against Carling
et al.'s 0.77. This script takes the gradient of the mean forward speed over the last period
(as a fraction of l/T) through the coupled run, with respect to the midline's tail
half-amplitude A (0.125 l), the envelope's offset c (0.03125), the wavelength (1 l) and the
Reynolds number Re_f = l^2/(T nu) (5333), checks the amplitude derivative against a central
difference, and prints each as an elasticity (d ln U / d ln p) and as the value that alone
would raise the speed by the factor 0.77 / 0.50 on a straight line. The run is short (the eel
still accelerates), so the figures compare parameters; they are not final speeds.

Set-up: the shipped case on a 6 l x 2 l domain at rest (no frame following, which is host
logic between chunks), l/104, dt = T/300, 4 periods, float64, ``remat`` per step.
Run: ``python benchmarks/eel_sensitivity.py [--cells-per-l 104] [--periods 4]``.
"""

from __future__ import annotations

import argparse
import dataclasses

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402

from _derivatives import central_difference, header, value_and_jacobian  # noqa: E402
from finray import coupling  # noqa: E402
from finray.bodies import window as win  # noqa: E402
from finray.casefile import build_setup, load_case, shipped_case_text  # noqa: E402
from finray.fluid import flow  # noqa: E402
from finray.mbd.motion import MidlineHingeAngle, Ramp  # noqa: E402

NAMES = ("tail amplitude / l", "envelope offset", "wavelength / l", "Re_f")
CARLING = 0.77
CONVERGED = 0.50  # finray's grid-converged speed / wave speed over 15 periods (docs/coupling.md)


def speed_ratio(cells_per_l: int, periods: float):
    """``f(params) -> U / (l/T)`` over the last period, ``params`` as in ``NAMES``."""
    spec = load_case(shipped_case_text("carling-eel"), label="carling-eel.toml", overrides={
        "domain.size": [0.48, 0.16], "domain.reference_at": [0.24, 0.08], "domain.cells_per_length": cells_per_l,
        "domain.follow": [False, False], "time.periods": periods, "domain.precision": "float64"})
    s = build_setup(spec)
    m0 = s.model
    plan = win.plan_windows(s.grid, s.shapes, lift=s.config.lift, names=m0.names)
    ratios = coupling.density_ratios(m0)
    length, period = 0.08, 1.2
    per = int(round(s.n_steps / periods))
    re0 = length ** 2 / (period * float(s.flow.nu))

    def law(old, amp, off, lam):
        if isinstance(old, Ramp):
            return dataclasses.replace(old, law=law(old.law, amp, off, lam))
        if isinstance(old, MidlineHingeAngle):
            return dataclasses.replace(old, amplitude=amp, offset=off, wavelength=lam)
        return old

    def f(p):
        model = dataclasses.replace(m0, laws=tuple(law(x, p[0], p[1], p[2]) for x in m0.laws))
        prm = flow.params(s.grid, nu=length ** 2 / (period * p[3]))
        cs = coupling.CoupledState(s.state, flow.initial_state(s.grid))
        _, info = coupling.run_coupled(cs, s.dt, model, s.shapes, s.grid, prm, s.n_steps, s.config,
                                       density_ratio=ratios, windows=plan, remat=True)
        x = info.state.position[:, 0]
        return -(x[-1] - x[-1 - per]) / (per * s.dt) / (length / period)  # swims towards -x

    return f, s, re0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cells-per-l", type=int, default=104)
    p.add_argument("--periods", type=float, default=4.0)
    args = p.parse_args(argv)
    f, s, re0 = speed_ratio(args.cells_per_l, args.periods)
    p0 = jnp.asarray([0.125, 0.03125, 1.0, re0])
    print(header())
    print(f"carling-eel, 6 l x 2 l at rest, {s.grid.shape[0]} x {s.grid.shape[1]} cells (l/{args.cells_per_l}), "
          f"{s.n_steps} steps of T/300, float64")
    fj, u0, g, t_f, t_g = value_and_jacobian(f, p0)
    u0 = float(u0)
    print(f"speed over period {args.periods:g}: {u0:.4f} of the wave speed (forward {t_f:.0f} s, "
          f"gradient {t_g:.0f} s, both with compilation)")
    fd = float(central_difference(fj, p0, 0))
    print(f"check: dU/dA reverse mode {g[0]:+.5f}, central difference {fd:+.5f}")
    factor = CARLING / CONVERGED
    print(f"{'parameter':<20}{'value':>10}{'dU/dp':>12}{'d lnU/d lnp':>13}   alone, U x {factor:.2f} "
          f"({CARLING} / {CONVERGED}) needs (linear)")
    target = factor * u0  # the factor between Carling's speed and finray's converged one
    for k, name in enumerate(NAMES):
        val = float(p0[k])
        need = val + (target - u0) / g[k] if g[k] != 0 else float("inf")
        print(f"{name:<20}{val:>10.4g}{g[k]:>+12.4g}{g[k] * val / u0:>+13.3f}   {name} = {need:.4g}")


if __name__ == "__main__":
    main()
