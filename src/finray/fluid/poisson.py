"""Direct pressure solve on the MAC grid by per-axis real-to-real transforms.

The compact MAC Laplacian ``div(grad p)`` (cell-centred ``p``) is diagonalised axis by axis; with
the eigenvalues of the *discrete* 3-point operator the solve is exact to round-off, so the projected
velocity is discretely divergence-free (methods.md 4.1, Schumann & Sweet 1988, J. Comput. Phys. 75,
123).  Per axis, with ``N`` cells of spacing ``h``:

=====================  =====================  ==========================================
pressure BC (lo, hi)   transform (orthonormal)  eigenvalue ``lambda_k h^2``
=====================  =====================  ==========================================
periodic               DFT                     ``-4 sin^2(pi k / N)``
Neumann, Neumann       DCT-II                  ``-4 sin^2(pi k / 2N)``, k = 0..N-1
Dirichlet, Dirichlet   DST-II                  ``-4 sin^2(pi (k+1) / 2N)``
Neumann, Dirichlet     DCT-IV                  ``-4 sin^2(pi (2k+1) / 4N)``
Dirichlet, Neumann     DST-IV                  ``-4 sin^2(pi (2k+1) / 4N)``
=====================  =====================  ==========================================

``jax.scipy.fft`` offers only the DCT-II (through a complex FFT); here the DCT-II/III use a real FFT
(Makhoul 1980), the DST-II is built from the DCT-II with
``DST-II(x)_k = DCT-II((-1)^n x_n)_{N-1-k}`` and DCT-IV/DST-IV from one complex FFT of length
``2N`` (``X_k = Re/-Im[exp(-i pi (2k+1)/4N) FFT_2N(x_n exp(-i pi n / 2N))_k]``).  All transforms are
orthonormal, so each real transform's inverse is its transpose (DCT-IV/DST-IV are involutions).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from finray.fluid.grid import Grid, divergence, gradient

__all__ = [
    "dct2", "idct2", "dst2", "idst2", "dct4", "dst4",
    "axis_transform", "eigenvalues", "solve_poisson", "pressure_projection",
]


def _move(x, axis):
    return jnp.moveaxis(x, axis, -1)


def _ortho_factor(n, dtype):
    f = np.full(n, np.sqrt(1.0 / (2 * n)))
    f[0] = np.sqrt(1.0 / (4 * n))
    return jnp.asarray(f, dtype)


def _twiddle(n, dtype):
    cdt = jnp.complex128 if dtype == jnp.float64 else jnp.complex64
    k = np.arange(n // 2 + 1)
    return jnp.asarray(np.exp(-1j * np.pi * k / (2 * n)), cdt)


def dct2(x, axis=-1):
    """Orthonormal DCT-II along ``axis`` (scipy ``dct(type=2, norm='ortho')``).

    Makhoul (1980) with a *real* FFT of length N: ``v`` = even samples then odd samples reversed,
    ``z_k = e^{-i pi k / 2N} rfft(v)_k`` and ``X_k = 2 Re z_k``, ``X_{N-k} = -2 Im z_k``.
    """
    y = _move(x, axis)
    n = y.shape[-1]
    v = jnp.concatenate([y[..., ::2], jnp.flip(y[..., 1::2], axis=-1)], axis=-1)
    z = jnp.fft.rfft(v, axis=-1) * _twiddle(n, y.dtype)
    lo = 2 * z.real
    hi = jnp.flip(-2 * z.imag[..., 1:(n + 1) // 2], axis=-1)
    X = jnp.concatenate([lo, hi], axis=-1).astype(y.dtype) * _ortho_factor(n, y.dtype)
    return jnp.moveaxis(X, -1, axis)


def idct2(x, axis=-1):
    """Inverse of :func:`dct2` (orthonormal DCT-III): ``z_k = (X_k - i X_{N-k}) / 2`` undone."""
    y = _move(x, axis)
    n = y.shape[-1]
    X = y / _ortho_factor(n, y.dtype)
    m = n // 2 + 1
    Xr = jnp.concatenate([jnp.zeros_like(X[..., :1]), jnp.flip(X[..., 1:], axis=-1)], axis=-1)[..., :m]
    z = jax.lax.complex(X[..., :m], -Xr) * 0.5
    v = jnp.fft.irfft(z * jnp.conj(_twiddle(n, y.dtype)), n=n, axis=-1).astype(y.dtype)
    half = (n + 1) // 2
    even, odd = v[..., :half], jnp.flip(v[..., half:], axis=-1)
    if n % 2:
        odd = jnp.concatenate([odd, jnp.zeros_like(odd[..., :1])], axis=-1)
    out = jnp.stack([even, odd], axis=-1).reshape(y.shape[:-1] + (2 * half,))[..., :n]
    return jnp.moveaxis(out, -1, axis)


def _alternating(n, dtype):
    return jnp.asarray((-1.0) ** np.arange(n), dtype)


def dst2(x, axis=-1):
    """Orthonormal DST-II from the DCT-II: ``DST-II(x)_k = DCT-II((-1)^n x_n)_{N-1-k}``."""
    y = _move(x, axis)
    s = _alternating(y.shape[-1], y.dtype)
    return jnp.moveaxis(jnp.flip(dct2(y * s), axis=-1), -1, axis)


def idst2(x, axis=-1):
    """Inverse of :func:`dst2` (orthonormal DST-III): the steps of :func:`dst2` reversed."""
    y = _move(x, axis)
    s = _alternating(y.shape[-1], y.dtype)
    return jnp.moveaxis(idct2(jnp.flip(y, axis=-1)) * s, -1, axis)


def _type4(x, axis, sine: bool):
    y = _move(x, axis)
    n = y.shape[-1]
    cdt = jnp.complex128 if y.dtype == jnp.float64 else jnp.complex64
    k = np.arange(n)
    pre = jnp.asarray(np.exp(-1j * np.pi * k / (2 * n)), cdt)
    post = jnp.asarray(np.exp(-1j * np.pi * (2 * k + 1) / (4 * n)) * np.sqrt(2.0 / n), cdt)
    z = jnp.fft.fft(y.astype(cdt) * pre, n=2 * n, axis=-1)[..., :n] * post
    out = -z.imag if sine else z.real
    return jnp.moveaxis(out.astype(y.dtype), -1, axis)


def dct4(x, axis=-1):
    """Orthonormal DCT-IV (scipy ``dct(type=4, norm='ortho')``); its own inverse."""
    return _type4(x, axis, sine=False)


def dst4(x, axis=-1):
    """Orthonormal DST-IV (scipy ``dst(type=4, norm='ortho')``); its own inverse."""
    return _type4(x, axis, sine=True)


#: (forward, inverse) per axis transform name; 'fft' is handled separately (complex)
_REAL = {"dct2": (dct2, idct2), "dst2": (dst2, idst2), "dct4": (dct4, dct4), "dst4": (dst4, dst4)}


def axis_transform(grid: Grid, axis: int) -> str:
    """Name of the transform that diagonalises the MAC Laplacian along ``axis``."""
    lo, hi = grid.pressure_bc(axis)
    if lo == "periodic":
        return "fft"
    return {("neumann", "neumann"): "dct2", ("dirichlet", "dirichlet"): "dst2",
            ("neumann", "dirichlet"): "dct4", ("dirichlet", "neumann"): "dst4"}[(lo, hi)]


def eigenvalues(n: int, h: float, kind: str) -> np.ndarray:
    """Exact eigenvalues of the 3-point operator along one axis (float64, in transform order)."""
    k = np.arange(n, dtype=np.float64)
    theta = {"fft": np.pi * k / n, "dct2": np.pi * k / (2 * n), "dst2": np.pi * (k + 1) / (2 * n),
             "dct4": np.pi * (2 * k + 1) / (4 * n), "dst4": np.pi * (2 * k + 1) / (4 * n)}[kind]
    return -4.0 * np.sin(theta) ** 2 / h ** 2


def _symbol(grid: Grid, dtype):
    d = grid.ndim
    lam = np.zeros(grid.shape)
    for a in range(d):
        shp = [1] * d
        shp[a] = grid.shape[a]
        lam = lam + eigenvalues(grid.shape[a], grid.h, axis_transform(grid, a)).reshape(shp)
    singular = grid.pressure_singular
    if singular:
        lam.flat[0] = 1.0  # the constant mode; its coefficient is set to zero below
    inv = 1.0 / lam
    if singular:
        inv.flat[0] = 0.0
    return jnp.asarray(inv, dtype)


def solve_poisson(f: jax.Array, grid: Grid) -> jax.Array:
    """Solve ``laplacian(p, grid) = f`` exactly (to round-off).

    When the operator is singular (no Dirichlet face) the mean of ``f`` is removed first (the
    compatibility condition) and the mean of ``p`` is zero.
    """
    dtype = f.dtype
    if grid.pressure_singular:
        f = f - jnp.mean(f)
    kinds = [axis_transform(grid, a) for a in range(grid.ndim)]
    d = grid.ndim
    inv = _symbol(grid, dtype)
    # Real transforms act on the last axis; keep the array in a permuted layout between them so
    # that each axis is moved to the end once on the way in and once on the way out.
    perm = list(range(d))
    y = f

    def to_end(y, perm, a):
        pos = perm.index(a)
        if pos != d - 1:
            y = jnp.moveaxis(y, pos, -1)
            perm = perm[:pos] + perm[pos + 1:] + [a]
        return y, perm

    real = [a for a in reversed(range(d)) if kinds[a] != "fft"]
    for a in real:
        y, perm = to_end(y, perm, a)
        y = _REAL[kinds[a]][0](y, axis=-1)
    inv = jnp.transpose(inv, perm)
    per = tuple(i for i, a in enumerate(perm) if kinds[a] == "fft")
    if per:
        shp = y.shape
        y = jnp.fft.rfftn(y, axes=per)
        inv = inv[tuple(slice(0, y.shape[i]) if i == per[-1] else slice(None) for i in range(d))]
        y = jnp.fft.irfftn(y * inv, s=[shp[i] for i in per], axes=per).astype(dtype)
    else:
        y = y * inv
    for a in reversed(real):
        y, perm = to_end(y, perm, a)
        y = _REAL[kinds[a]][1](y, axis=-1)
    return jnp.transpose(y, np.argsort(perm))


def pressure_projection(u, grid: Grid, div_target=None, refine: int | None = None):
    """Project face velocities ``u`` onto ``div u = div_target`` (0 by default).

    Solves ``laplacian(phi) = div(u) - div_target`` and returns ``(u - grad(phi), phi)``.  With the
    exact eigenvalues this leaves ``div(u_new) - div_target`` at round-off (Chorin 1968 projection on
    the MAC grid).  Boundary faces with a Neumann pressure condition keep their (prescribed) normal
    velocity; outflow faces (p = 0) are corrected.  Multiply ``phi`` by ``1/dt`` to get the pressure.

    ``refine`` extra solves on the remaining divergence (iterative refinement) remove the part of
    the round-off that grows with the condition number of the Laplacian (~ N^2); in float32 one
    refinement brings ``|div u| h / |u|`` from ~1e-6 down to ~1e-7 on large grids.  ``None``
    (default) means 1 for float32 and 0 for float64.
    """
    if refine is None:
        refine = 1 if u[0].dtype == jnp.float32 else 0
    phi = 0.0
    for _ in range(refine + 1):
        rhs = divergence(u, grid)
        if div_target is not None:
            rhs = rhs - div_target
        dphi = solve_poisson(rhs, grid)
        g = gradient(dphi, grid)
        u = tuple(ua - ga for ua, ga in zip(u, g))
        phi = phi + dphi
    return u, phi
