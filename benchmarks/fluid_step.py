"""Fluid solver benchmark: cost per cell and step, memory, and the full-resolution validations.

    .venv/bin/python benchmarks/fluid_step.py            # everything (tens of minutes on 2 CPU cores)
    .venv/bin/python benchmarks/fluid_step.py --perf     # only ns/cell/step and bytes/cell
    .venv/bin/python benchmarks/fluid_step.py --quick    # CI resolutions, a minute or two

Prints one JSON object per item (keys as in the summary.json of issue 3) and the device used.
OpenFOAM's icoFoam comparison is run only if ``icoFoam`` is on the PATH (it is not installed in the
development container); otherwise it says so.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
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


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="coarse (CI) resolutions")
    ap.add_argument("--perf", action="store_true", help="only the cost per cell and step")
    ap.add_argument("--dtype", default="float32", choices=["float32", "float64"])
    args = ap.parse_args(argv)
    dtype = jnp.dtype(args.dtype)
    print(json.dumps({"device": str(jax.devices()[0]), "platform": platform.platform(),
                      "processor": platform.processor(), "jax": jax.__version__,
                      "cpu_count": __import__("os").cpu_count()}), flush=True)

    big2d = (256, 256) if args.quick else (1024, 1024)
    big3d = (32, 32, 32) if args.quick else ((128, 128, 128) if jax.devices()[0].platform != "cpu"
                                             else (64, 64, 64))
    from finray.fluid.flow import StepConfig
    for shape, bcs, label in [
        (big2d, None, "cavity walls (DCT x DCT)"),
        (big2d, [("periodic", "periodic")] * 2, "periodic (FFT x FFT)"),
        (big3d, None, "3D cavity walls (DCT^3)"),
    ]:
        for cfg in (StepConfig(), StepConfig(refine=0)):
            t0 = time.perf_counter()
            show(f"step_cost {label}", V.step_cost(shape, bcs, dtype=dtype, config=cfg), t0)
    if shutil.which("icoFoam") is None:
        print(json.dumps({"case": "icoFoam", "status": "not available on this machine (no OpenFOAM); "
                          "no ratio measured"}), flush=True)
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
