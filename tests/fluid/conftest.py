import finray  # noqa: F401  (enables x64 so float64 tests can run; fluid dtypes are explicit)
import numpy as np
import pytest

from finray.fluid import Grid

# all pressure-relevant face kinds; 'noslip'/'slip'/'inflow' are Neumann, 'outflow' is Dirichlet
AXIS_PAIRS = [("periodic", "periodic"), ("noslip", "noslip"), ("outflow", "outflow"),
              ("slip", "outflow"), ("outflow", "noslip")]


def zero_wall_normals(grid, u):
    """Random fields: set the normal velocity of Neumann boundary faces to zero (compatible data)."""
    out = []
    for a, c in enumerate(u):
        c = np.array(c)
        if not grid.is_periodic(a):
            for side in (0, 1):
                if grid.kind(a, side) != "outflow":
                    idx = [slice(None)] * c.ndim
                    idx[a] = 0 if side == 0 else -1
                    c[tuple(idx)] = 0.0
        out.append(c)
    return out


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


def random_velocity(grid, rng, dtype):
    import jax.numpy as jnp
    u = [rng.standard_normal(grid.face_shape(a)) for a in range(grid.ndim)]
    return tuple(jnp.asarray(c, dtype) for c in zero_wall_normals(grid, u))


__all__ = ["AXIS_PAIRS", "zero_wall_normals", "random_velocity", "Grid"]
