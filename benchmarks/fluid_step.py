"""Fluid solver benchmark: cost per cell and step, memory, and the full-resolution validations.

    .venv/bin/python benchmarks/fluid_step.py            # everything (tens of minutes on 2 CPU cores)
    .venv/bin/python benchmarks/fluid_step.py --perf     # only ns/cell/step and bytes/cell
    .venv/bin/python benchmarks/fluid_step.py --quick    # CI resolutions, a minute or two
    .venv/bin/python benchmarks/fluid_step.py --sphere 10 14 20   # only the sphere, at D/h = 10, 14, 20
    .venv/bin/python benchmarks/fluid_step.py --sphere 20 28 --quarter   # the same in a quarter domain
    .venv/bin/python benchmarks/fluid_step.py --cylinder 16 24 32   # only the Re = 100 cylinder, at D/h = 16, 24, 32
    .venv/bin/python benchmarks/fluid_step.py --cylinder 16 --cylinder-upstream 8 --cylinder-domain 24 16 --advection quick

Prints one JSON object per item (keys as in the summary.json of issue 3) and the device used.
Side by side, in the same run, OpenFOAM's ``icoFoam`` on its lid-driven cavity tutorial with the
GAMG pressure solver on the same 2D grid, ``dt`` and ``nu`` (``benchmarks/icofoam.py``; serial and
on 2 MPI ranks), and the ratio of seconds per cell-step.  If OpenFOAM is not installed this part
says so and is skipped (``--no-icofoam`` skips it always).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time

import finray  # noqa: F401  (x64 available; fluid dtypes are explicit)
import jax
import jax.numpy as jnp

from finray.fluid import validation as V


def show(name, res, t0):
    res = dict(res)
    res["wall_s"] = round(time.perf_counter() - t0, 2)
    print(json.dumps({"case": name, **res}, default=float), flush=True)


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def compare_icofoam(n, finray_cost, steps, nprocs, variants=None):
    """icoFoam on the same n x n cavity (same dt = 0.2 h, nu = 1e-3) and the ratio of s/cell-step
    to finray's default step and to each of ``variants`` (name -> step_cost result: the step
    with ``refine=1``, one refinement solve per projection and no warm start; ``refine=0``,
    two exact solves and nothing else; ``one_projection``, the ``rk2-lagged-pressure`` scheme,
    one exact solve per step)."""
    import icofoam  # benchmarks/icofoam.py, beside this script

    for k in nprocs:
        t0 = time.perf_counter()
        try:
            res = icofoam.run(n, steps, nu=1e-3, dt=0.2 / n, nprocs=k)
        except Exception as e:  # the comparison must never stop the benchmark
            res = {"case": "icoFoam", "status": f"failed: {type(e).__name__}: {e}"}
        if res.get("status") == "ok":
            f = finray_cost["ns_per_cell_step"] * 1e-9
            res["finray_s_per_cell_step"] = f
            res["finray_bytes_per_cell"] = finray_cost["bytes_per_cell"]
            res["ratio_icofoam_over_finray"] = res["s_per_cell_step"] / f
            for name, c in (variants or {}).items():
                f0 = c["ns_per_cell_step"] * 1e-9
                res[f"finray_{name}_s_per_cell_step"] = f0
                res[f"ratio_icofoam_over_finray_{name}"] = res["s_per_cell_step"] / f0
        show(f"icoFoam {n}x{n} cavity, {k} rank{'s' if k > 1 else ''}", res, t0)
        if res.get("status") != "ok" and "not available" in res.get("status", ""):
            break


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="coarse (CI) resolutions")
    ap.add_argument("--perf", action="store_true", help="only the cost per cell and step")
    ap.add_argument("--size2d", type=int, metavar="N",
                    help="cells per side of the 2D cost grids (default 1024, 256 with --quick)")
    ap.add_argument("--size3d", type=int, nargs="+", metavar="N",
                    help="cells per side of the 3D cost grids, one or more (default 128, 32 with --quick; the "
                         "GPU aim of issue 3 is at 256 or more)")
    ap.add_argument("--configs", nargs="+", metavar="NAME", choices=["default", "refine1", "refine0", "one_projection"],
                    help="step variants to time (default all four; the floor, the icoFoam ratio and its "
                         "variants need 'default')")
    ap.add_argument("--dtype", default="float32", choices=["float32", "float64"])
    ap.add_argument("--no-icofoam", action="store_true", help="skip the OpenFOAM icoFoam comparison")
    ap.add_argument("--icofoam-steps", type=int, default=10, help="icoFoam steps (the first 2 untimed)")
    ap.add_argument("--icofoam-np", type=int, nargs="+", default=[1, 2], help="icoFoam MPI ranks to run")
    ap.add_argument("--sphere", type=int, nargs="+", metavar="D_OVER_H",
                    help="only the Re = 100 sphere, at these cells per diameter (a grid-convergence study)")
    ap.add_argument("--quarter", action="store_true",
                    help="with --sphere: compute the quarter y, z >= 0 of the domain, its two cut faces "
                         "mirror planes (the same flow at a quarter of the cost)")
    ap.add_argument("--sphere-domain", type=float, nargs=2, default=[10.0, 6.0], metavar=("LX", "LYZ"),
                    help="with --sphere: domain length and width in diameters (default 10 6; the centre "
                         "3 D from the inflow)")
    ap.add_argument("--sphere-upstream", type=float, default=3.0, metavar="X0",
                    help="with --sphere: distance of the centre from the inflow in diameters (default 3)")
    ap.add_argument("--sphere-t-end", type=float, default=25.0, metavar="T",
                    help="with --sphere: simulated time in D/U (default 25)")
    ap.add_argument("--cylinder", type=int, nargs="+", metavar="D_OVER_H",
                    help="only the Re = 100 cylinder, at these cells per diameter (a grid-convergence study)")
    ap.add_argument("--cylinder-domain", type=float, nargs=2, default=[28.0, 16.0], metavar=("LX", "LY"),
                    help="with --cylinder: domain length and width in diameters (default 28 16)")
    ap.add_argument("--cylinder-upstream", type=float, default=12.0, metavar="X0",
                    help="with --cylinder: distance of the centre from the inflow in diameters (default 12)")
    ap.add_argument("--cylinder-t-end", type=float, default=100.0, metavar="T",
                    help="with --cylinder: simulated time in D/U, statistics over its last third (default 100)")
    ap.add_argument("--advection", default=None, choices=["quick", "central", "upwind"],
                    help="with --cylinder or --sphere: the convection scheme (default central differences, "
                         "the validation set-up; quick is the solver's default)")
    ap.add_argument("--band-time", type=float, default=None, metavar="C",
                    help="with --cylinder or --sphere: the timed penalisation (flow.StepConfig band_time = "
                         "C h/U and pressure_guess), whose steady state does not depend on dt (default: each "
                         "stage imposes the mask's solid fraction)")
    args = ap.parse_args(argv)
    if args.band_time is not None and not args.band_time > 0:
        ap.error(f"--band-time must be positive, got {args.band_time}")
    cylinder_only = ("cylinder_domain", "cylinder_upstream", "cylinder_t_end")
    if not args.cylinder and any(getattr(args, o) != ap.get_default(o) for o in cylinder_only):
        ap.error("--cylinder-domain, --cylinder-upstream and --cylinder-t-end go with --cylinder")
    if args.advection is not None and not (args.cylinder or args.sphere):
        ap.error("--advection goes with --cylinder or --sphere")
    scheme = {} if args.advection is None else {"advection": args.advection}

    def penalty(res):
        return {} if args.band_time is None else {"band_time": args.band_time / res, "pressure_guess": True}
    if args.cylinder and args.sphere:
        ap.error("give --cylinder or --sphere, not both")
    if args.cylinder:
        clx, cly = args.cylinder_domain
        cx0 = args.cylinder_upstream
        if min(args.cylinder) < 4:
            ap.error(f"--cylinder needs at least 4 cells per diameter, got {min(args.cylinder)}")
        if not (cx0 >= 1.0 and clx >= cx0 + 2.0 and cly >= 2.0):
            ap.error(f"--cylinder-domain and --cylinder-upstream need X0 >= 1, LX >= X0 + 2 and LY >= 2 "
                     f"(diameters), got LX {clx:g}, LY {cly:g}, X0 {cx0:g}")
        if not args.cylinder_t_end > 0:
            ap.error(f"--cylinder-t-end must be positive, got {args.cylinder_t_end:g}")
    if args.sphere and min(args.sphere) < 4:
        ap.error(f"--sphere needs at least 4 cells per diameter, got {min(args.sphere)}")
    sphere_only = ("quarter", "sphere_domain", "sphere_upstream", "sphere_t_end")
    if not args.sphere and any(getattr(args, o) != ap.get_default(o) for o in sphere_only):
        ap.error("--quarter, --sphere-domain, --sphere-upstream and --sphere-t-end go with --sphere")
    lx, lyz = args.sphere_domain
    x0 = args.sphere_upstream
    if not (x0 >= 1.0 and lx >= x0 + 2.0 and lyz >= 1.5):
        ap.error(f"--sphere-domain and --sphere-upstream need X0 >= 1, LX >= X0 + 2 and LYZ >= 1.5 "
                 f"(diameters), got LX {lx:g}, LYZ {lyz:g}, X0 {x0:g}")
    if not args.sphere_t_end > 0:
        ap.error(f"--sphere-t-end must be positive, got {args.sphere_t_end:g}")
    if args.sphere and args.quarter:
        odd = [r for r in args.sphere if abs(r * lyz / 2 - round(r * lyz / 2)) > 1e-9]
        if odd:
            ap.error(f"--quarter needs D/h * LYZ / 2 to be a whole number of cells; not so for D/h = {odd}")
    small = [n for n in ([] if args.size2d is None else [args.size2d]) + (args.size3d or []) if n < 8]
    if small:
        ap.error(f"--size2d and --size3d need at least 8 cells per side, got {small[0]}")
    dtype = jnp.dtype(args.dtype)
    print(json.dumps({"device": str(jax.devices()[0]), "platform": platform.platform(),
                      "processor": cpu_model(), "jax": jax.__version__,
                      "cpu_count": __import__("os").cpu_count()}), flush=True)

    def progress_printer(label, t0):
        """A ``progress(t, t_end, steps)`` callback printing the simulated time and an ETA."""
        def progress(t, t_end, steps):
            wall = time.perf_counter() - t0
            eta = wall * (t_end - t) / max(t, 1e-12)
            print(f"  {label}: t = {t:.2f} of {t_end:g}, {steps} steps, {wall:.0f} s, ETA {eta:.0f} s",
                  file=sys.stderr, flush=True)
        return progress

    if args.cylinder:
        for res in args.cylinder:
            t0 = time.perf_counter()
            show(f"cylinder-re100 D/h={res}",
                 V.cylinder_re100(res=res, dtype=dtype, lx=clx, ly=cly, upstream=cx0, t_end=args.cylinder_t_end,
                                  progress=progress_printer(f"cylinder D/h={res}", t0), **scheme, **penalty(res)), t0)
        return 0

    if args.sphere:
        for res in args.sphere:
            t0 = time.perf_counter()
            show(f"sphere-re100 D/h={res}{' (quarter domain)' if args.quarter else ''}",
                 V.sphere_re100(res=res, dtype=dtype, quarter=args.quarter, lx=lx, lyz=lyz, upstream=x0,
                                t_end=args.sphere_t_end, progress=progress_printer(f"sphere D/h={res}", t0),
                                **scheme, **penalty(res)), t0)
        return 0

    n2 = args.size2d or (256 if args.quick else 1024)
    big2d = (n2, n2)
    big3ds = [(n, n, n) for n in (args.size3d or [32 if args.quick else 128])]  # the 3D case: 128
    from finray.fluid.flow import ONE_PROJECTION, StepConfig
    configs = {"default": StepConfig(), "refine1": StepConfig(refine=1), "refine0": StepConfig(refine=0),
               "one_projection": StepConfig(time_scheme=ONE_PROJECTION)}
    if args.configs:
        configs = {k: v for k, v in configs.items() if k in args.configs}
    cost = {}
    grids = [(big2d, None, "cavity walls (DCT x DCT)"), (big2d, [("periodic", "periodic")] * 2, "periodic (FFT x FFT)")]
    grids += [(b, None, f"3D cavity walls (DCT^3, {b[0]}^3)" if len(big3ds) > 1 else "3D cavity walls (DCT^3)")
              for b in big3ds]
    for shape, bcs, label in grids:
        for name, cfg in configs.items():
            t0 = time.perf_counter()
            res = V.step_cost(shape, bcs, dtype=dtype, config=cfg, repeats=5)  # best of 5
            res["step"] = f"{name} ({cfg.time_scheme}, refine={cfg.refine})"
            cost[(label, name)] = res
            show(f"step_cost {label}", res, t0)
        if "default" not in configs or "one_projection" not in configs:
            continue
        # the floor the transforms set: the default RK2 step makes two exact solves, the
        # one-projection step one
        t0 = time.perf_counter()
        res = V.solve_cost(shape, bcs, dtype=dtype, repeats=5)
        res["floor_ns_per_cell_step"] = 2 * res["ns_per_cell_solve"]
        res["floor_share_of_step"] = res["floor_ns_per_cell_step"] / cost[(label, "default")]["ns_per_cell_step"]
        res["one_projection_floor_share"] = (res["ns_per_cell_solve"]
                                             / cost[(label, "one_projection")]["ns_per_cell_step"])
        res["default_over_one_projection"] = (cost[(label, "default")]["ns_per_cell_step"]
                                              / cost[(label, "one_projection")]["ns_per_cell_step"])
        show(f"solve_cost {label}", res, t0)
    if args.no_icofoam or "default" not in configs:
        why = "--no-icofoam" if args.no_icofoam else "no 'default' in --configs"
        print(json.dumps({"case": "icoFoam", "status": f"skipped ({why})"}), flush=True)
    else:
        walls = "cavity walls (DCT x DCT)"
        compare_icofoam(big2d[0], cost[(walls, "default")], args.icofoam_steps, args.icofoam_np,
                        {name: cost[(walls, name)] for name in configs if name != "default"})
    if args.perf:
        return 0

    q = args.quick
    for name, fn in [
        ("taylor-green-2d", lambda: V.taylor_green_2d(quick=q)),
        ("taylor-green-3d (ABC Beltrami flow)", lambda: V.beltrami_3d(quick=q)),
        ("cavity-re100", lambda: V.cavity(100.0, quick=q)),
        ("cavity-re1000", lambda: V.cavity(1000.0, quick=q, n=64 if q else 128, t_end=40.0 if q else 60.0)),
        ("cylinder-re40 D/h=10", lambda: V.cylinder_re40(res=10)),
        ("cylinder-re40 D/h=20", lambda: V.cylinder_re40(res=20)),
        ("cylinder-re100", lambda: V.cylinder_re100(quick=q)),
        ("sphere-re100", lambda: V.sphere_re100(quick=q)),
    ] + ([] if q else [("cylinder-re40 D/h=20, 24 D x 20 D", lambda: V.cylinder_re40(res=20, lx=24.0, ly=20.0,
                                                                                   t_end=40.0))]):
        t0 = time.perf_counter()
        show(name, fn(), t0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
