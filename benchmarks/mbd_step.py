"""Cost of one jit-compiled RK4 step of the tree MBD, and vmap batch throughput.

Prints microseconds per step for random planar-free 3D trees of 3, 10 and 50
bodies (prescribed hinges, vacuum), measured over a ``lax.scan`` of many steps
inside one compiled call, and model-steps per second for a ``vmap`` batch of
1,000 ten-body models against a Python loop over single models.

Run: ``python benchmarks/mbd_step.py`` (add ``--quick`` for a fast smoke run).
Aims (issue 2): < 50 us per step for 10 bodies; batch >= 100x the loop.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import finray  # noqa: F401  (enables x64)
from finray.mbd import Body, Hinge, build_model, initial_state, inertia, rk4_step
from finray.mbd.motion import Sinusoid


def chain_tree(n, seed=0, amp=0.5):
    rng = np.random.default_rng(seed)
    parent = [-1] + [int(rng.integers(max(0, j - 3), j)) for j in range(1, n)]
    bodies = [Body(f"b{j}", inertia.box(*rng.uniform(0.2, 1.0, size=3), 1.0)) for j in range(n)]
    hinges = [None] + [
        Hinge.mdh(alpha=rng.uniform(-1, 1), d=rng.uniform(0.3, 1.0), r=rng.uniform(-0.2, 0.2),
                  mode="prescribed", law=Sinusoid(amp, 1.0, rng.uniform(0, 6)))
        for _ in range(1, n)
    ]
    return build_model(bodies, parent, hinges, dim=3)


def time_call(fn, *args, repeats=5):
    jax.block_until_ready(fn(*args))  # compile + warm
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return best


def per_step_us(model, n_steps, dt=1e-3):
    state = initial_state(model)

    @jax.jit
    def run(state):
        def body(s, _):
            return rk4_step(model, s, dt), None
        return jax.lax.scan(body, state, None, length=n_steps)[0]

    t0 = time.perf_counter()
    jax.block_until_ready(run(state))
    compile_s = time.perf_counter() - t0
    return time_call(run, state) / n_steps * 1e6, compile_s


def batch_throughput(n_models, n_bodies, n_steps, dt=1e-3, loop_models=20):
    models = [chain_tree(n_bodies, seed=0) for _ in range(1)]
    base = models[0]
    # a batch of models differing in their numbers (inertias and gait amplitudes)
    rng = np.random.default_rng(1)
    scale = jnp.asarray(rng.uniform(0.5, 2.0, size=n_models))
    batch = jax.vmap(lambda s: jax.tree_util.tree_map(lambda x: x * 1.0, base.replace(
        inertia=base.inertia * s)))(scale)
    state0 = initial_state(base)
    states = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n_models,) + x.shape), state0)

    def run_one(model, state):
        def body(s, _):
            return rk4_step(model, s, dt), None
        return jax.lax.scan(body, state, None, length=n_steps)[0]

    run_batch = jax.jit(jax.vmap(run_one))
    t_batch = time_call(run_batch, batch, states, repeats=3)
    run_single = jax.jit(run_one)
    singles = [jax.tree_util.tree_map(lambda x: x[i], batch) for i in range(loop_models)]
    jax.block_until_ready(run_single(singles[0], state0))

    def loop():
        out = None
        for m in singles:
            out = run_single(m, state0)
        return out

    t0 = time.perf_counter()
    jax.block_until_ready(loop())
    t_loop = (time.perf_counter() - t0) / loop_models * n_models
    return n_models * n_steps / t_batch, n_models * n_steps / t_loop


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--quick", action="store_true")
    args = p.parse_args(argv)
    n_steps = 200 if args.quick else 2000
    print(f"finray {finray.__version__}, jax {jax.__version__}, device {jax.devices()[0].device_kind}, "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, python {sys.version.split()[0]}")
    print("RK4 step of the tree MBD (3D, prescribed hinges, float64):")
    for n in (3, 10, 50):
        us, comp = per_step_us(chain_tree(n), n_steps if n < 50 else n_steps // 4)
        print(f"  {n:3d} bodies: {us:8.2f} us/step   (compile {comp:.1f} s)")
    nm = 100 if args.quick else 1000
    nb = 10
    batch, loop = batch_throughput(nm, nb, 20 if args.quick else 200)
    print(f"vmap batch of {nm} {nb}-body models: {batch:,.0f} model-steps/s; "
          f"loop over single models: {loop:,.0f} model-steps/s; ratio {batch / loop:.0f}x")


if __name__ == "__main__":
    main()
