"""Shared pieces of the benchmarks that differentiate a coupled run: the header line, a timed
value and Jacobian, and a central difference to check one column of it."""

from __future__ import annotations

import os
import platform
import time

import jax
import numpy as np

import finray


def header() -> str:
    return (f"finray {finray.__version__}, jax {jax.__version__} on {jax.devices()[0]}; "
            f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs")


def value_and_jacobian(f, p0):
    """``f(p0)``, its Jacobian by reverse mode, and the wall times of both (with compilation)."""
    fj = jax.jit(f)
    t0 = time.perf_counter()
    value = np.asarray(fj(p0))
    t1 = time.perf_counter()
    jac = np.asarray(jax.jit(jax.jacrev(f))(p0))
    t2 = time.perf_counter()
    return fj, value, jac, t1 - t0, t2 - t1


def central_difference(fj, p0, k: int, eps: float = 1e-3):
    """``(f(p0 + eps e_k) - f(p0 - eps e_k)) / (2 eps)``."""
    return (np.asarray(fj(p0.at[k].add(eps))) - np.asarray(fj(p0.at[k].add(-eps)))) / (2 * eps)
