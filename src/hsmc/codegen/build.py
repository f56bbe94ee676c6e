"""Write generated C to disk, compile it with the system's C compiler, load it with ctypes.

What the software-in-the-loop tests and ``hsmc codegen --check`` use: a
:class:`CController` calls the compiled ``hsmc_step`` / ``hsmc_eval``.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

from .arduino import sketch
from .c99 import SOURCE

#: The flags the generated C must compile cleanly with.
STRICT_FLAGS = ("-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-std=c99", "-pedantic", "-Werror")


#: The shared library :func:`compile_shared` builds in the source folder.
LIBRARY = "libhsmc_controller.so"


def _sketch_ident(out: Path, sketch_name: str | None) -> str:
    """The sketch's identifier: ``sketch_name``, or the folder's name ("": no sketch)."""
    name = out.resolve().name if sketch_name is None else sketch_name
    return "".join(c if c.isalnum() or c == "_" else "_" for c in name)


def file_names(gen, out_dir, sketch_name: str | None = None) -> list[str]:
    """The names of the files :func:`write` writes into ``out_dir`` (checked before)."""
    ident = _sketch_ident(Path(out_dir), sketch_name)
    return [*gen.files, *([f"{ident}.ino"] if ident else [])]


def write(gen, out_dir, sketch_name: str | None = None) -> list[Path]:
    """Write the C files (and, unless ``sketch_name`` is ``""``, the Arduino sketch).

    The sketch is named after ``out_dir`` by default (the Arduino IDE wants the folder and
    the ``.ino`` to share a name). Returns the paths written.
    """
    out = Path(out_dir)
    texts = dict(gen.files)
    ident = _sketch_ident(out, sketch_name)
    if ident:  # made first: a sketch refused (its rate, say) leaves no file written
        texts[f"{ident}.ino"] = sketch(gen, ident)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in texts.items():
        (out / name).write_text(text)
        paths.append(out / name)
    return paths


def compiler() -> str:
    """The system's C compiler (``$CC``, else ``cc``, ``gcc``, ``clang``)."""
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return cand
    raise RuntimeError("no C compiler found (set CC or install cc/gcc/clang)")


def compile_shared(src_dir, flags=STRICT_FLAGS) -> Path:
    """Compile ``hsmc_controller.c`` in ``src_dir`` to ``libhsmc_controller.so`` there.

    Raises
    ------
    RuntimeError
        With the compiler's messages, if it fails (with ``-Werror``: if it warns).
    """
    src_dir = Path(src_dir)
    lib = src_dir / LIBRARY
    cmd = [compiler(), *flags, "-o", str(lib), str(src_dir / SOURCE), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0 or res.stderr.strip():
        raise RuntimeError(f"{' '.join(cmd)} failed (rc {res.returncode}):\n{res.stderr}")
    return lib


class CController:
    """The compiled controller, callable from Python.

    Parameters
    ----------
    lib_path : path
        The shared library from :func:`compile_shared`.
    precision : {"double", "float"}
        The ``hsmc_real`` it was generated with.
    """

    def __init__(self, lib_path, precision: str = "double"):
        real = ctypes.c_double if precision == "double" else ctypes.c_float
        self.real, self.dtype = real, (np.float64 if precision == "double" else np.float32)

        class State(ctypes.Structure):
            _fields_ = [(n, real) for n in ("x5", "x6", "zeta", "s", "S", "u")]

        self._lib = ctypes.CDLL(str(lib_path))
        vec4 = real * 4
        self._vec4 = vec4
        self._lib.hsmc_init.argtypes = [ctypes.POINTER(State), vec4]
        self._lib.hsmc_init.restype = None
        self._lib.hsmc_eval.argtypes = [vec4, real, real, vec4]
        self._lib.hsmc_eval.restype = ctypes.c_int
        self._lib.hsmc_step.argtypes = [ctypes.POINTER(State), vec4, real, ctypes.POINTER(real)]
        self._lib.hsmc_step.restype = ctypes.c_int
        self.state = State()

    def init(self, y) -> None:
        """``hsmc_init`` with the measured state ``y`` of shape (4,)."""
        self._lib.hsmc_init(ctypes.byref(self.state), self._vec4(*map(float, y)))

    def step(self, y, h: float) -> tuple[float, int]:
        """``hsmc_step``: returns ``(u, code)`` and advances the internal state."""
        u = self.real(0.0)
        code = self._lib.hsmc_step(
            ctypes.byref(self.state), self._vec4(*map(float, y)), float(h), ctypes.byref(u)
        )
        return float(u.value), int(code)

    def eval(self, y, x5: float, x6: float) -> tuple[float, float, float, float, int]:
        """``hsmc_eval``: ``(u, zeta, s, S, code)``, the law's outputs in the law's order."""
        out = self._vec4()
        code = self._lib.hsmc_eval(self._vec4(*map(float, y)), float(x5), float(x6), out)
        return out[0], out[1], out[2], out[3], int(code)

    @property
    def internal(self) -> tuple[float, float]:
        """``(x5, x6)`` held by the C state."""
        return float(self.state.x5), float(self.state.x6)
