"""A numba cfunc as a shared library (hsmc.sim.native_loop): numba's runtime reached through
its pointers, in a process that never imports numba."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from hsmc.jit import numba as load_numba
from hsmc.sim import native_loop
from hsmc.sim.kernel_cache import _c_compiler

pytestmark = pytest.mark.skipif(_c_compiler() is None, reason="no C compiler to link with")


def _cfunc():
    nb = load_numba()

    def fill(p, n):
        out = nb.carray(p, (n,))
        if n > 5:
            raise ValueError("more than five")
        tmp = np.empty(n)  # an array made inside: numba's memory manager (NRT_*)
        for i in range(n):
            tmp[i] = np.sin(0.1 * i) ** 2.5
        out[:] = tmp[::-1]

    sig = nb.types.void(nb.types.CPointer(nb.types.float64), nb.types.int64)
    return nb.cfunc(sig)(fill)


def _build(cf, lib, tmp_path, compiler=None):
    return native_loop.build_library(*native_loop.cfunc_ir(cf), lib, compiler or _c_compiler(),
                                     tmp_path, native_loop.numba_target())  # fmt: skip


def test_the_library_runs_numbas_code_without_numba(tmp_path):
    cf = _cfunc()
    lib = tmp_path / "fill.so"
    runtime = _build(cf, lib, tmp_path)
    # it allocates and can raise: both runtimes are called through pointers
    assert any(r.startswith("NRT_") for r in runtime)
    assert any(r.startswith("numba_") for r in runtime)
    expected = np.full(4, -1.0)
    cf.ctypes(expected.ctypes.data_as(cf.ctypes.argtypes[0]), 4)  # numba's own JIT
    code = f"""
import ctypes, json, sys
import numpy as np
from hsmc.sim import native_loop
fn = native_loop.open_library({str(lib)!r}, {runtime!r}, [ctypes.c_void_p, ctypes.c_int64])
out = np.full(4, -1.0)
fn(out.ctypes.data, 4)
loaded = "numba" in sys.modules
import numba  # afterwards, as a process that loads numba later does: its package whole
numba.njit(lambda n: np.ones(n).sum())(3)
assert numba._helperlib.c_helpers and numba.core.runtime._nrt_python.c_helpers
bad = np.full(6, -1.0)
fn(bad.ctypes.data, 6)  # raises inside: said on stderr, returns
print(json.dumps([out.tolist(), bad.tolist(), loaded]))
"""
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    out, bad, numba_loaded = json.loads(res.stdout)
    assert not numba_loaded
    assert out == expected.tolist()  # the same bits as numba's JIT
    assert out == [np.sin(0.1 * i) ** 2.5 for i in (3, 2, 1, 0)]
    assert bad == [-1.0] * 6  # nothing written past the raise
    assert "ValueError" in res.stderr and "more than five" in res.stderr


def test_a_library_without_its_runtime_pointer_is_refused(tmp_path):
    cf = _cfunc()
    lib = tmp_path / "fill.so"
    runtime = _build(cf, lib, tmp_path)
    with pytest.raises(ValueError, match="'printf' is not a function of numba's runtime"):
        native_loop.open_library(lib, [*runtime, "printf"], [])
    with pytest.raises(ImportError, match="numba's runtime has no numba_no_such_helper"):
        native_loop.open_library(lib, ["numba_no_such_helper"], [])
    with pytest.raises(OSError, match="linking the loop failed"):
        _build(cf, lib, tmp_path, shutil.which("false") or "false")
