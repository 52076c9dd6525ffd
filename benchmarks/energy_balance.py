"""Energy balance of the self-propelled three-link swimmer at several resolutions (issue 4).

Claim checked: over a period the mean actuator input power equals the mean power delivered to
the fluid (``methods.md`` 3.3: ``<P_in> = -<P_h>`` when the bodies' kinetic energy is periodic).
The swimmer (``finray.swimmers.three_link`` with ``--aspect``, paper eq. 16, Re = 200, density
ratio 1) swims in a periodic ``6a x 4a`` box; after ``--periods - 1`` periods of start-up the last
period is analysed. Printed per resolution (cells per link length ``a``):

* ``P_in``: eq. 34 with the projection's actuator torques ``info.torque``;
* ``-P_h``: power of the bodies on the fluid from the surface-stress wrenches;
* ``dKE/dt``: mean rate of the bodies' kinetic energy over the window (the balance is
  ``P_in + P_h = dKE/dt``; it is small, the gait is nearly periodic);
* ``err``: ``(P_in + P_h - dKE/dt) / P_in``, the energy-balance error;
* ``P_fluid``: the fluid's own budget ``dE_fluid/dt + 2 mu int (1 - chi) D:D`` from the fields
  (kinetic energy outside the masks), and its difference from ``-P_h`` (two independent
  measures of the power that reaches the fluid);
* whole field: ``dE_field/dt + 2 mu int D:D`` over the whole momentum field (bodies included,
  no weighting), and how far ``P_in`` exceeds it: what the scheme dissipates besides viscosity
  (the penalisation's resets of the band, upwinding, the projections), also in units of
  ``h sqrt(Re) / a``, the cell over the boundary layer's thickness (0.56-0.77 at Re 12.5, 50
  and 200, ``docs/power.md``);
* ``tau_id/tau``: amplitude ratio (least squares) and correlation of the inverse-dynamics
  actuator torque (surface-stress wrenches, finite-difference accelerations) against the
  projection's torque, and the rms of their difference over the rms torque.

In the penalised one-field scheme the projection's constraint work ``P_in`` goes to the whole
momentum field; the part ``-P_h`` that the fluid outside the masks receives is smaller by what
the penalisation dissipates in the smeared interface band (about two cells), a first-order
effect in ``h`` relative to the boundary-layer thickness. Run:
``python benchmarks/energy_balance.py [--resolutions 16,24,32,48] [--aspect 4] [--periods 2]
[--mask-shift 1] [--lift-origin surface] [--advection central]``.
Measured figures (aspect 4 and 10, a/16 to a/128; ``--re 50`` and ``--re 12.5``): ``docs/power.md``.
"""

from __future__ import annotations

import argparse
import math
import time

import jax
import jax.numpy as jnp
import numpy as np

from finray import coupling, power, swimmers
from finray.bodies import geometry as geo
from finray.errors import FinrayError
from finray.fluid import diagnostics, flow
from finray.fluid.grid import Grid
from finray.mbd import initial_state


def swimmer_in_a_box(n: int, aspect: float, re: float = 200.0, box=(6.0, 4.0), float64: bool = False):
    """Three-link swimmer (links of length a = 1, aspect ratio ``aspect``) in a periodic box, ``n`` cells per a."""
    model = swimmers.three_link(aspect=aspect)
    shapes = tuple(geo.Ellipse(1.0, 1.0 / aspect) for _ in range(3))
    Lx, Ly = box
    grid = Grid((int(round(Lx * n)), int(round(Ly * n))), 1.0 / n, [("periodic", "periodic")] * 2,
                origin=(-Lx / 2, -Ly / 2), dtype=jnp.float64 if float64 else jnp.float32)
    return model, shapes, grid, flow.params(grid, nu=1.0 / re)  # theta_dot_max a^2 / nu = Re


def energy_balance(n: int, aspect: float, periods: float = 2.0, steps_per_period: int = 500,
                   sample_every: int = 10, re: float = 200.0, float64: bool = False,
                   mask_shift: float = 0.0, lift_origin: str = "band", advection: str = "quick") -> dict:
    """Run the swimmer and return the figures of the last period (see the module docstring);
    ``mask_shift``, ``lift_origin``, ``advection``: :class:`finray.fluid.flow.StepConfig`'s, cells
    by which the masks' smoothed band is moved into the bodies, where the surface stress is
    sampled from, and the convection scheme."""
    config = flow.StepConfig(mask_shift=mask_shift, lift_origin=lift_origin, advection=advection)
    model, shapes, grid, prm = swimmer_in_a_box(n, aspect, re, float64=float64)
    T = 2 * math.pi
    dt = T / steps_per_period
    n_steps = int(round(periods * steps_per_period))
    def energy_fn(cs):
        fe = power.fluid_energy(model, shapes, grid, cs, prm, mask_shift=mask_shift)
        return fe, prm.rho * diagnostics.viscous_dissipation(cs.fluid.u, grid, prm.nu)  # and the whole field's

    energy_fn = jax.jit(energy_fn)
    cs0 = coupling.CoupledState(initial_state(model), flow.initial_state(grid))
    samples, times = [energy_fn(cs0)], [0.0]

    def record(cs, info):
        samples.append(energy_fn(cs))
        times.append(float(cs.mbd.t))

    t0 = time.perf_counter()
    _, infos = coupling.simulate_coupled(model, shapes, grid, prm, initial_state(model), dt, n_steps,
                                         chunk=sample_every, config=config, callback=record)
    wall = time.perf_counter() - t0
    info = power.stack_infos(infos)
    cols = power.power_columns(model, shapes, info, period=T)
    summ = power.power_summary(model, shapes, info, period=T, columns=cols)
    fe = power.FluidEnergy(*(np.asarray([getattr(s[0], f) for s in samples]) for f in power.FluidEnergy._fields))
    t_end = float(cols["t"][-1])
    fl = power.fluid_power(fe, np.asarray(times), t_end - T, t_end)
    # the whole field's budget: its kinetic energy (bodies included) and all its viscous dissipation
    whole = power.fluid_power(fe._replace(kinetic=fe.total_kinetic, dissipation=np.asarray([s[1] for s in samples])),
                              np.asarray(times), t_end - T, t_end)
    win = power.period_window(cols["t"], T)
    tau = np.asarray(info.torque)[win]
    tid, base = power.inverse_dynamics_torques(model, info.state, power.hydrodynamic_wrenches(
        model, shapes, info.forces).total)
    tid = tid[win]
    fit = dict(ratio=[float(tau[:, j] @ tid[:, j] / (tau[:, j] @ tau[:, j])) for j in (1, 2)],
               corr=[float(np.corrcoef(tau[:, j], tid[:, j])[0, 1]) for j in (1, 2)],
               rms=[float(np.sqrt(np.mean((tid[:, j] - tau[:, j]) ** 2) / np.mean(tau[:, j] ** 2))) for j in (1, 2)],
               base_residual=float(np.sqrt(np.mean(base[win] ** 2))))
    p_in, p_h = summ["P_in"], summ["P_h"]
    return dict(n=n, aspect=aspect, cells_thick=n / aspect, steps_per_period=steps_per_period, wall=wall,
                P_in=p_in, minus_P_h=-p_h, P_h_pressure=summ["P_h_pressure"], P_h_viscous=summ["P_h_viscous"],
                dKE=summ["dKE_body_dt"], error=summ["energy_balance"], P_fluid=fl["P_fluid"],
                fluid_vs_surface=(fl["P_fluid"] + p_h) / -p_h, dissipation=fl["dissipation"],
                dE_fluid=fl["dE_fluid_dt"], P_field=whole["P_fluid"], dissipation_field=whole["dissipation"],
                speed=summ["speed"], torque=fit)


def auto_steps_per_period(n: int, aspect: float, re: float = 200.0) -> int:
    """Steps per period: 500 below 40 cells per a, 1000 from there (the CFL limit), and at least the
    viscous stability limit's, rounded up to a hundred (1500 at a/96 and 2600 at a/128, Re 200)."""
    _, _, grid, prm = swimmer_in_a_box(n, aspect, re)
    need = 2 * math.pi / float(flow.viscous_dt(grid, prm.nu))
    return max(500 if n < 40 else 1000, 100 * math.ceil(need / 100))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--resolutions", default="16,24,32,48", help="cells per link length a")
    p.add_argument("--aspect", type=float, default=4.0, help="link aspect ratio (the paper's swimmer: 10)")
    p.add_argument("--periods", type=float, default=2.0)
    p.add_argument("--steps-per-period", default="auto",
                   help="'auto': 500, 1000 from 40 cells per a (CFL), more where the viscous limit needs them "
                        "(rounded up to hundreds)")
    p.add_argument("--re", type=float, default=200.0)
    p.add_argument("--float64", action="store_true")
    p.add_argument("--mask-shift", type=float, default=0.0,
                   help="cells by which the masks' band is moved into the bodies (solver.mask_shift)")
    p.add_argument("--lift-origin", default="band",
                   help="where the surface stress's lift distances start: 'band' (each band cell) or "
                        "'surface' (the surface point nearest it; solver.lift_origin)")
    p.add_argument("--advection", default="quick", help="the convection scheme (solver.advection): "
                   "'quick' (limited, the default), 'central' or 'upwind'")
    a = p.parse_args(argv)
    if not a.periods > 1:
        p.error(f"--periods must exceed 1 (the last period is analysed after a start-up), got {a.periods:g}")
    for flag, option in (("--advection", "advection"), ("--mask-shift", "mask_shift"), ("--lift-origin", "lift_origin")):
        try:
            flow.StepConfig(**{option: getattr(a, option)})
        except FinrayError as exc:
            p.error(f"{flag}: {exc}")
    rows = []
    for n in [int(x) for x in a.resolutions.split(",")]:
        spp = auto_steps_per_period(n, a.aspect, a.re) if a.steps_per_period == "auto" else int(a.steps_per_period)
        r = energy_balance(n, a.aspect, a.periods, spp, re=a.re, float64=a.float64, mask_shift=a.mask_shift,
                           lift_origin=a.lift_origin, advection=a.advection)
        rows.append(r)
        tb = r["torque"]
        print(f"a/{n} ({r['cells_thick']:.1f} cells thick, T/{spp}): P_in {r['P_in']:.5f}  -P_h {r['minus_P_h']:.5f} "
              f"(pressure {-r['P_h_pressure']:.5f}, viscous {-r['P_h_viscous']:.5f})  dKE/dt {r['dKE']:+.1e}  "
              f"err {100 * r['error']:.1f}%  |  P_fluid {r['P_fluid']:.5f} = dE/dt {r['dE_fluid']:.5f} + eps "
              f"{r['dissipation']:.5f}, vs -P_h {100 * r['fluid_vs_surface']:+.1f}%  |  whole field: "
              f"dE/dt + eps {r['P_field']:.5f} (eps {r['dissipation_field']:.5f}), P_in - that "
              f"{100 * (r['P_in'] - r['P_field']) / r['P_in']:.1f}% of P_in, "
              f"{(r['P_in'] - r['P_field']) / r['P_in'] / (math.sqrt(a.re) / n):.2f} h sqrt(Re)/a  |  tau_id/tau "
              f"{tb['ratio'][0]:.3f}, {tb['ratio'][1]:.3f} (corr {min(tb['corr']):.4f}, rms diff "
              f"{100 * max(tb['rms']):.1f}%)  U {r['speed']:.4f}  [{r['wall']:.0f} s]", flush=True)
    for r0, r1 in zip(rows, rows[1:]):
        order = math.log(r0["error"] / r1["error"]) / math.log(r1["n"] / r0["n"])
        print(f"a/{r0['n']} -> a/{r1['n']}: energy-balance error {100 * r0['error']:.1f}% -> {100 * r1['error']:.1f}%, "
              f"observed order {order:.2f}")


if __name__ == "__main__":
    main()
