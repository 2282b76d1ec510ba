"""numba's on-disk cache of the compiled kernel is keyed by both kernel sources.

numba keys a cached function by the file that defines it (its modification time and size) and by the
function's bytecode and closure; a change to ``kernels_rng.py`` alone, whose functions the kernel inlines, would
otherwise leave the stale kernel in the cache.  The kernel closes over ``SOURCE_VERSION``, a hash of both files,
which numba puts into its index key.  The first test checks that on the real kernel (no compilation needed); the
second shows the stale cache and its cure end to end on a pair of small modules in fresh processes.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba

from service.engine import kernels, kernels_rng

ROOT = Path(__file__).resolve().parents[1]


def _index_key(dispatcher) -> tuple:
    sig = (numba.typeof(1.0),)  # any signature: the key's other parts are what is compared
    return dispatcher._cache._index_key(sig, dispatcher.targetctx.codegen())


def test_the_kernels_cache_key_holds_a_hash_of_both_sources():
    assert kernels.SOURCE_VERSION == kernels.source_version(kernels.__file__, kernels_rng.__file__)
    for general, kernel in ((True, kernels._kernel), (False, kernels._area_kernel)):
        cells = [c.cell_contents for c in kernel.py_func.__closure__]
        assert kernels.SOURCE_VERSION in cells
        # another hash (kernels_rng.py edited) gives another index key for the same signature: a cache miss
        other = kernels._make_kernel(kernels.SOURCE_VERSION ^ 1, general)
        same = kernels._make_kernel(kernels.SOURCE_VERSION, general)
        assert _index_key(other) != _index_key(kernel)
        assert _index_key(same) == _index_key(kernel)
    assert _index_key(kernels._kernel) != _index_key(kernels._area_kernel)


HELPER = """
import numba

@numba.njit(cache=True, inline="always")
def value():
    return {value}
"""

KERNEL = """
import numba
from pathlib import Path

import helper
from service.engine.kernels import source_version

VERSION = source_version(__file__, helper.__file__)


@numba.njit(cache=True)
def plain():
    return helper.value()


def _make(version):
    @numba.njit(cache=True)
    def keyed():
        if version < 0:
            return -1.0
        return helper.value()

    return keyed


keyed = _make(VERSION)
print(plain(), keyed())
"""


def _run(tmp: Path) -> list[float]:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp / "cache"), "PYTHONPATH": os.pathsep.join([str(tmp), str(ROOT)])}
    out = subprocess.run(
        [sys.executable, str(tmp / "kern.py")], env=env, capture_output=True, text=True, timeout=120, check=True
    )
    return [float(v) for v in out.stdout.split()]


def test_an_edit_of_the_inlined_module_alone_recompiles(tmp_path):
    (tmp_path / "kern.py").write_text(textwrap.dedent(KERNEL))
    (tmp_path / "helper.py").write_text(HELPER.format(value="1.0"))
    assert _run(tmp_path) == [1.0, 1.0]
    assert any((tmp_path / "cache").rglob("*.nbi"))  # both were cached
    (tmp_path / "helper.py").write_text(HELPER.format(value="2.0  # edited"))
    plain, keyed = _run(tmp_path)
    assert plain == 1.0  # numba's own key: the stale kernel from the cache
    assert keyed == 2.0  # keyed by both sources' hash: recompiled
