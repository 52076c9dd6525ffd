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



# The longest test files first: with pytest-xdist (``--dist loadfile``, each file on one worker)
# the workers then end together instead of one finishing a long file alone.  The order within a
# file is kept.
_LONGEST_FIRST = ("fluid/test_immersed.py", "bodies/test_window.py", "mbd/test_pinocchio_oracle.py",
                  "mbd/test_projection.py", "mbd/test_conservation.py", "coupling/test_coupling.py",
                  "cases/test_caudal_cupping.py", "cli/test_runner.py")


def pytest_collection_modifyitems(config, items):
    def rank(item):
        path = item.nodeid.split("::")[0]
        return next((i for i, f in enumerate(_LONGEST_FIRST) if path.endswith(f)), len(_LONGEST_FIRST))

    items.sort(key=rank)
