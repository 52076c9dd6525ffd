import gc
import os
import sys

# The tests compile several hundred programs and run each for a few steps on coarse grids, so
# XLA's compilation, not the run, takes most of the suite's time. Its fast-compile settings
# (no LLVM optimisation) make compilation about three times faster; the programs compute the
# same operations. Set FINRAY_TEST_OPTIMIZE=1 to test with XLA's default optimisation.
# (Set before jax starts its backend, which reads XLA_FLAGS once; subprocesses inherit it.)
if os.environ.get("FINRAY_TEST_OPTIMIZE") != "1":
    os.environ["XLA_FLAGS"] = " ".join([os.environ.get("XLA_FLAGS", ""), "--xla_backend_optimization_level=0",
                                        "--xla_llvm_disable_expensive_passes=true"]).strip()

import jax  # noqa: E402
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

