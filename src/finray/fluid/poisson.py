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

``jax.scipy.fft`` offers only the DCT-II; the DST-II is built from it with
``DST-II(x)_k = DCT-II((-1)^n x_n)_{N-1-k}`` and DCT-IV/DST-IV from one complex FFT of length
``2N`` (``X_k = Re/-Im[exp(-i pi (2k+1)/4N) FFT_2N(x_n exp(-i pi n / 2N))_k]``).  All transforms are
orthonormal, so each real transform's inverse is its transpose (DCT-IV/DST-IV are involutions).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy import fft as jfft

from finray.fluid.grid import Grid, divergence, gradient

__all__ = [
    "dct2", "idct2", "dst2", "idst2", "dct4", "dst4",
    "axis_transform", "eigenvalues", "solve_poisson", "pressure_projection",
]


def _move(x, axis):
    return jnp.moveaxis(x, axis, -1)


def dct2(x, axis=-1):
    """Orthonormal DCT-II along ``axis`` (scipy ``dct(type=2, norm='ortho')``)."""
    return jfft.dct(x, type=2, axis=axis, norm="ortho")


def idct2(x, axis=-1):
    """Inverse of :func:`dct2` (orthonormal DCT-III)."""
    return jfft.idct(x, type=2, axis=axis, norm="ortho")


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
    y = f
    for a, kd in enumerate(kinds):
        if kd != "fft":
            y = _REAL[kd][0](y, axis=a)
    per = tuple(a for a, kd in enumerate(kinds) if kd == "fft")
    inv = _symbol(grid, dtype)
    if per:
        y = jnp.fft.fftn(y, axes=per)
        y = jnp.fft.ifftn(y * inv, axes=per).real.astype(dtype)
    else:
        y = y * inv
    for a, kd in enumerate(kinds):
        if kd != "fft":
            y = _REAL[kd][1](y, axis=a)
    return y


def pressure_projection(u, grid: Grid, div_target=None):
    """Project face velocities ``u`` onto ``div u = div_target`` (0 by default).

    Solves ``laplacian(phi) = div(u) - div_target`` and returns ``(u - grad(phi), phi)``.  With the
    exact eigenvalues this leaves ``div(u_new) - div_target`` at round-off (Chorin 1968 projection on
    the MAC grid).  Boundary faces with a Neumann pressure condition keep their (prescribed) normal
    velocity; outflow faces (p = 0) are corrected.  Multiply ``phi`` by ``1/dt`` to get the pressure.
    """
    rhs = divergence(u, grid)
    if div_target is not None:
        rhs = rhs - div_target
    phi = solve_poisson(rhs, grid)
    g = gradient(phi, grid)
    return tuple(ua - ga for ua, ga in zip(u, g)), phi
