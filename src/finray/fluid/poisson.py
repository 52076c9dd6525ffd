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
``N/2`` (even ``N``, :func:`dct4`) or ``2N`` (odd ``N``).  All transforms are orthonormal, so each
real transform's inverse is its transpose (DCT-IV/DST-IV are involutions).  In 2D, and in 3D
without DCT-II/DST-II axes, :func:`solve_poisson` does not apply the DCT-II/DST-II axis by axis:
it takes one real FFT over those axes and the periodic ones and solves in one pass over that
spectrum (derivation in its docstring).
"""

from __future__ import annotations

import itertools

import jax
import jax.numpy as jnp
import numpy as np

from finray.fluid.grid import FluidError, Grid, divergence, gradient

__all__ = [
    "dct2", "idct2", "dst2", "idst2", "dct4", "dst4",
    "axis_transform", "eigenvalues", "solve_poisson", "pressure_projection", "divergence_residual",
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
    """Orthonormal DCT-IV (DST-IV with ``sine``) along ``axis``.

    Even ``N``: one complex FFT of length ``N/2``.  With
    ``z_n = (x_{2n} + i x_{N-1-2n}) exp(-i pi (4n+1) / 4N)`` and
    ``w_k = 2 exp(-i pi k / N) FFT_{N/2}(z)_k``, the unnormalised transform is
    ``X_{2k} = Re w_k``, ``X_{N-1-2k} = -Im w_k``.  Odd ``N``: a zero-padded complex FFT of length
    ``2N``, ``X_k = Re[exp(-i pi (2k+1)/4N) FFT_2N(x_n exp(-i pi n / 2N))_k]``.  The DST-IV is
    ``DST-IV(x)_k = (-1)^k DCT-IV(x_{N-1-n})_k``.
    """
    y = _move(x, axis)
    n = y.shape[-1]
    cdt = jnp.complex128 if y.dtype == jnp.float64 else jnp.complex64
    if sine:
        y = jnp.flip(y, axis=-1)
    if n % 2 == 0:
        j = np.arange(n // 2)
        pre = jnp.asarray(np.exp(-1j * np.pi * (4 * j + 1) / (4 * n)), cdt)
        post = jnp.asarray(2 * np.exp(-1j * np.pi * j / n) * np.sqrt(1.0 / (2 * n)), cdt)
        z = jax.lax.complex(y[..., ::2], jnp.flip(y[..., 1::2], axis=-1)) * pre
        w = jnp.fft.fft(z, axis=-1) * post
        # even slots X_{2k} = Re w_k; odd slots X_{N-1-2k} = -Im w_k, in reverse order
        out = jnp.stack([w.real, jnp.flip(-w.imag, axis=-1)], axis=-1).reshape(y.shape)
    else:
        k = np.arange(n)
        pre = jnp.asarray(np.exp(-1j * np.pi * k / (2 * n)), cdt)
        post = jnp.asarray(np.exp(-1j * np.pi * (2 * k + 1) / (4 * n)) * np.sqrt(2.0 / n), cdt)
        out = (jnp.fft.fft(y.astype(cdt) * pre, n=2 * n, axis=-1)[..., :n] * post).real
    out = out.astype(y.dtype)
    if sine:
        out = out * _alternating(n, out.dtype)
    return jnp.moveaxis(out, -1, axis)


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


def _subsets(axes):
    return [c for r in range(len(axes) + 1) for c in itertools.combinations(axes, r)]


def _along(v, a, d):
    """A vector ``v`` (NumPy or JAX) shaped to broadcast along axis ``a`` of ``d``."""
    shp = [1] * d
    shp[a] = -1
    return v.reshape(shp)


def _negate_index(y, axis):
    """``y[(N - k) mod N]`` along ``axis`` (the DFT index of ``-k``), as a reversal shifted by one
    (``lax.pad``) and a select at ``k = 0``: elementwise, so it fuses into its consumer."""
    n = y.shape[axis]
    if n == 1:
        return y
    cfg = [(0, 0, 0)] * y.ndim
    cfg[axis] = (1, -1, 0)
    shifted = jax.lax.pad(jnp.flip(y, axis=axis), jnp.zeros((), y.dtype), cfg)
    first = jax.lax.broadcasted_iota(jnp.int32, y.shape, axis) == 0
    return jnp.where(first, y, shifted)


def _makhoul_permutation(n: int) -> np.ndarray:
    """Makhoul's (1980) order: even samples, then odd samples reversed (``v_j = x_{perm[j]}``)."""
    return np.concatenate([np.arange(0, n, 2), np.arange(1, n, 2)[::-1]])


def _makhoul_order(x, axis):
    return jnp.take(x, jnp.asarray(_makhoul_permutation(x.shape[axis])), axis=axis)


def _makhoul_unorder(v, axis):
    return jnp.take(v, jnp.asarray(np.argsort(_makhoul_permutation(v.shape[axis]))), axis=axis)


def _axis_eigenvalues(n: int, h: float, kind: str, k) -> np.ndarray:
    """Eigenvalue at spectral index ``k`` of an axis in :func:`solve_poisson`'s order (a DST-II axis
    is a DCT-II axis of the modulated samples: its index ``N-1-j`` is the DCT-II's ``j``)."""
    lam = eigenvalues(n, h, kind)
    return lam[n - 1 - k] if kind == "dst2" else lam[k]


def _solve_spectral(f: jax.Array, grid: Grid) -> jax.Array:
    """All DCT-II/DST-II axes and the periodic ones in one real FFT (see :func:`solve_poisson`)."""
    dtype = f.dtype
    d = grid.ndim
    h = grid.h
    shape = grid.shape
    cdt = jnp.complex128 if dtype == jnp.float64 else jnp.complex64
    kinds = [axis_transform(grid, a) for a in range(d)]
    four = [a for a in range(d) if kinds[a] in ("dct4", "dst4")]
    mak = [a for a in range(d) if kinds[a] in ("dct2", "dst2")]
    ffts = [a for a in range(d) if kinds[a] not in ("dct4", "dst4")]
    # DST-II axes: the DCT-II of the (-1)^n-modulated samples, modulated again on the way out
    sign = {a: _along(_alternating(shape[a], dtype), a, d) for a in mak if kinds[a] == "dst2"}
    x = f
    for a in mak:
        x = _makhoul_order(x * sign[a] if a in sign else x, a)
    for a in four:
        x = _type4(x, a, sine=kinds[a] == "dst4")
    V = jnp.fft.rfftn(x, axes=ffts) if ffts else x
    last = ffts[-1] if ffts else None
    nk = V.shape  # the stored spectrum's length per axis (half along the real FFT's axis)

    # per-axis vectors (eigenvalues at k and at N - k, k >= 1 indicator, phases); the barrier keeps
    # XLA from folding the coefficients below into full-size constants (8 complex arrays in 3D)
    vec = {}
    for a in range(d):
        k = np.arange(nk[a])
        vec["lam", a] = _axis_eigenvalues(shape[a], h, kinds[a], k)
        if a in mak:
            vec["lam_r", a] = _axis_eigenvalues(shape[a], h, kinds[a], np.where(k >= 1, shape[a] - k, 0))
            vec["ind", a] = (k >= 1).astype(float)
            vec["ph", a] = -1j * np.exp(1j * np.pi * k / shape[a]) * (k >= 1)
    vec = {key: jnp.asarray(_along(v, key[1], d), cdt if key[0] == "ph" else dtype) for key, v in vec.items()}
    vec = jax.lax.optimization_barrier(vec)
    recip = {}  # 1 / Lambda(R_T k) where T lies within M_k, else 0
    for T in _subsets(mak):
        L = sum(vec["lam_r" if a in T else "lam", a] for a in range(d))
        m = 1.0
        for a in T:
            m = m * vec["ind", a]
        recip[T] = jnp.where(L == 0, 0.0, m / jnp.where(L == 0, 1.0, L))
    half = 1.0
    for a in mak:
        half = half * (1.0 - 0.5 * vec["ind", a])
    for a in mak:  # fast Walsh-Hadamard: recip[Q] <- sum_T (-1)^|Q & T| recip[T]
        for T in [T for T in recip if a not in T]:
            Ta = tuple(sorted(T + (a,)))
            recip[T], recip[Ta] = recip[T] + recip[Ta], recip[T] - recip[Ta]
    out = 0.0
    for Q in _subsets(mak):
        c = half * recip[Q]
        if Q:  # i^|Q| phi_Q(k); zero where k_a = 0 for some a in Q
            ph = (1j) ** len(Q)
            for a in Q:
                ph = ph * vec["ph", a]
            c = c * ph
        if last in Q:
            src = V
            for b in ffts[:-1]:
                if b not in Q:
                    src = _negate_index(src, b)
            src = jnp.conj(src)
        else:
            src = V
            for a in Q:
                src = _negate_index(src, a)
        out = out + c * src
    y = jnp.fft.irfftn(out, s=[shape[a] for a in ffts], axes=ffts).astype(dtype) if ffts else out.astype(dtype)
    for a in four:
        y = _type4(y, a, sine=kinds[a] == "dst4")
    for a in reversed(mak):
        y = _makhoul_unorder(y, a)
        if a in sign:
            y = y * sign[a]
    return y


def _inverse_symbol(grid: Grid, dtype, perm) -> jax.Array:
    """``1 / Lambda`` of the per-axis solve with its axes in the order ``perm``; 0 for the
    constant mode of a singular operator.

    ``Lambda`` is the sum of the axes' eigenvalues (:func:`eigenvalues`).  It is built in the
    graph from those ``d`` vectors by a broadcast sum: a full-grid array made on the host would
    enter the compiled step as a constant, one per solve, which XLA then folds through the
    transforms' reshapes (seconds per copy at 176 x 104 x 104, docs/fluid.md).
    """
    d = grid.ndim
    lam = jnp.zeros((1,) * d, dtype)
    for i, a in enumerate(perm):
        shp = [1] * d
        shp[i] = grid.shape[a]
        lam = lam + jnp.asarray(eigenvalues(grid.shape[a], grid.h, axis_transform(grid, a)).reshape(shp), dtype)
    if grid.pressure_singular:  # the constant mode; its coefficient is set to zero
        zero = lam == 0
        return jnp.where(zero, jnp.zeros((), dtype), 1 / jnp.where(zero, jnp.ones((), dtype), lam))
    return 1 / lam


def _solve_by_axes(f: jax.Array, grid: Grid) -> jax.Array:
    """Per-axis solve: each axis's real transform in turn (moved last), the symbol, the inverses."""
    dtype = f.dtype
    if grid.pressure_singular:
        f = f - jnp.mean(f)
    kinds = [axis_transform(grid, a) for a in range(grid.ndim)]
    d = grid.ndim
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
    inv = _inverse_symbol(grid, dtype, perm)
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


def solve_poisson(f: jax.Array, grid: Grid) -> jax.Array:
    """Solve ``laplacian(p, grid) = f`` exactly (to round-off).

    When the operator is singular (no Dirichlet face) the constant mode of ``f`` is dropped (the
    compatibility condition) and the mean of ``p`` is zero.

    In 2D, and in 3D without DCT-II/DST-II axes, the DCT-II/DST-II axes are not transformed one by
    one (:func:`_solve_spectral`).  The samples are put in Makhoul's order along each of them (after a
    ``(-1)^n`` modulation for the DST-II) and one real FFT over them and the periodic axes gives
    ``V``.  With ``U = prod_a w_a^{k_a} V``, ``w_a = exp(-i pi / 2N_a)``, the DCT-II coefficients
    ``X`` satisfy, axis by axis, ``U = C X`` with ``C_a = (I - i R_a) / 2`` (``R_a``: index
    ``k -> N_a - k``; ``C_a = 1/2`` at ``k = 0``), so the solve ``X -> X / Lambda`` is, in ``V``,

        V'(k) = sum_{Q subset M_k} c_Q(k) phi_Q(k) V(R_Q k),
        c_Q(k) = i^|Q| 2^-|M_k| sum_{T subset M_k} (-1)^|Q & T| / Lambda(R_T k),

    with ``M_k`` the DCT axes where ``k_a >= 1`` and ``phi_Q = W(R_Q k) / W(k)``.  ``V(R_Q k)``
    outside the half spectrum of the real FFT is ``conj V(-R_Q k)``.  This is one pass over the
    spectrum instead of a forward and an inverse transform per axis, each with a transposition:
    1.4-1.8x faster on 1024^2 (docs/fluid.md).  DCT-IV/DST-IV axes (one Neumann and one Dirichlet
    face) are transformed first and are then diagonal.  In 3D with DCT-II/DST-II axes the spectral
    path is no faster and its chunk needs 15-35 bytes per cell more, so the per-axis solve
    (:func:`_solve_by_axes`) is used there.
    """
    if grid.ndim == 2 or all(axis_transform(grid, a) not in ("dct2", "dst2") for a in range(grid.ndim)):
        return _solve_spectral(f, grid)
    return _solve_by_axes(f, grid)


def divergence_residual(div, target):
    """``div - target`` for a divergence target given as ``None`` (zero), a cell array or a
    callable ``residual(div) -> div - target`` (see :func:`pressure_projection`)."""
    if target is None:
        return div
    if callable(target):
        out = target(div)
        if jnp.shape(out) != jnp.shape(div):
            raise FluidError(f"the divergence target's residual returned shape {jnp.shape(out)}, "
                             f"expected the cell shape {jnp.shape(div)}")
        return out
    if not hasattr(target, "shape") or jnp.shape(target) != jnp.shape(div):
        raise FluidError(f"divergence target must be None, a callable residual(div) or an array of the "
                         f"cell shape {jnp.shape(div)}, got {type(target).__name__} "
                         f"{getattr(target, 'shape', '')}".rstrip())
    return div - target


def pressure_projection(u, grid: Grid, div_target=None, refine: int | None = None, start=None,
                        refine_if=None):
    """Project face velocities ``u`` onto ``div u = div_target`` (0 by default).

    ``div_target`` is a cell array or a callable ``residual(div) -> div - target``
    (:func:`divergence_residual`): a source that is nonzero in a few small regions (the masks of
    immersed bodies) can then be subtracted there, in place, without a full-grid array of it.
    Solves ``laplacian(phi) = div(u) - div_target`` and returns ``(u - grad(phi), phi)``.  With the
    exact eigenvalues this leaves ``div(u_new) - div_target`` at round-off (Chorin 1968 projection on
    the MAC grid).  Boundary faces with a Neumann pressure condition keep their (prescribed) normal
    velocity; outflow faces (p = 0) are corrected.  Multiply ``phi`` by ``1/dt`` to get the pressure.

    ``refine`` extra solves on the remaining divergence (iterative refinement) remove the part of
    the round-off that grows with the condition number of the Laplacian (~ N^2); in float32 one
    refinement brings ``|div u| h / |u|`` from ~1e-6 down to ~1e-7 on large grids.  ``None``
    (default) means 1 for float32 and 0 for float64.

    ``start`` (cells), a guess of ``phi`` such as the previous stage's, warm-starts the
    projection: ``u - grad(start)`` is projected and ``phi = start + dphi``.  The result is the
    same in exact arithmetic; in floating point the round-off of the solve scales with ``|dphi|``
    instead of ``|phi|``, which does what a refinement solve does at the cost of one gradient.
    ``refine_if`` (a traced boolean) adds one refinement solve where it is true (``lax.cond``:
    the solve runs only then), e.g. when there is no guess.
    """
    if refine is None:
        refine = 1 if u[0].dtype == jnp.float32 else 0

    def correct(u, dphi, phi):
        return tuple(ua - ga for ua, ga in zip(u, gradient(dphi, grid))), phi + dphi

    def residual(u):
        return divergence_residual(divergence(u, grid), div_target)

    if start is None:
        u, phi = correct(u, solve_poisson(residual(u), grid), 0.0)
    else:
        # u - grad(start) is not materialised: it feeds the divergence, and the correction
        # subtracts both gradients in one pass, in the same order (the divergence left is that
        # of the rounded u - grad(start) the solve saw), each taken of its own potential (the
        # round-off of start + dphi would bring back what the warm start removes)
        gs = gradient(start, grid)
        dphi = solve_poisson(residual(tuple(ua - ga for ua, ga in zip(u, gs))), grid)
        u = tuple((ua - ga) - gd for ua, ga, gd in zip(u, gs, gradient(dphi, grid)))
        phi = start + dphi
    for _ in range(refine):
        u, phi = correct(u, solve_poisson(residual(u), grid), phi)
    if refine_if is not None:
        def refinement(up):
            return correct(up[0], solve_poisson(residual(up[0]), grid), up[1])

        u, phi = jax.lax.cond(refine_if, refinement, lambda up: up, (u, phi))
    return u, phi
