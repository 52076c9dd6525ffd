import gc
import os
import sys

import jax
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "mbd"))


@pytest.fixture(autouse=True, scope="module")
def _free_compiled_code():
    """Drop each test module's compiled executables when it ends: a whole-suite process would
    otherwise keep thousands, and XLA's code mappings can exhaust the kernel's map count
    (vm.max_map_count, 65530 by default), which crashes a later compilation."""
    yield
    jax.clear_caches()
    gc.collect()

