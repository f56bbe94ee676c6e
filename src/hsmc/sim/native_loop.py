"""A numba ``cfunc`` as a shared library that runs without numba: the ahead-of-time loop.

Built from numba's and llvmlite's public pieces only: the cfunc's LLVM IR
(``cfunc.inspect_llvm()``, the code numba's own JIT runs) is compiled to an object by
llvmlite for the CPU, features and optimization level numba's JIT uses (no fast-math: the
same IR gives the same bits), and linked into a shared library by the C compiler Python's
extensions are built with. Opened with :mod:`ctypes`, it needs neither numba nor llvmlite.

numba's compiled code calls a few functions of numba's runtime: its memory manager
(``NRT_*``, for arrays made inside the loop) and helper library (``numba_*``, to raise an
exception). numba hands them to its JIT as addresses (the ``c_helpers`` tables of its two
runtime extension modules), not as linkable symbols, so the library calls each through a
pointer (a two-instruction function with the same signature, added to the IR) that
:func:`open_library` sets from those tables. The two extension modules load from their
files in about 50 ms without importing numba (their initialization sets up numba's memory
manager, as ``import numba`` does); a process that has numba loaded uses its own.
"""

from __future__ import annotations

import ctypes
import importlib.machinery
import importlib.util
import subprocess
import sys
from pathlib import Path

#: The library's entry point (the cfunc, renamed from numba's mangled name).
ENTRY = "hsmc_loop"
#: numba's runtime: ``prefix`` of the symbols numba's code calls, and the extension module
#: (under the numba package) whose ``c_helpers`` holds their addresses without the prefix
#: (the memory manager's keys drop ``NRT_``, the helper library's ``numba_``).
RUNTIME = {
    "NRT_": ("numba.core.runtime._nrt_python", "core/runtime"),
    "numba_": ("numba._helperlib", ""),
}
_POINTER = "hsmc_rt_"
_LOADED: dict = {}


def _runtime_prefix(name: str) -> str | None:
    return next((p for p in RUNTIME if name.startswith(p)), None)


def _trampoline(name: str, fn_type) -> str:
    """LLVM IR defining ``name`` (a runtime function, its type as llvmlite gives it) as a
    call through the pointer ``hsmc_rt_<name>``, which :func:`open_library` sets."""
    ret, *params = (str(t) for t in fn_type.elements)
    args = ", ".join(f"{t} %a{i}" for i, t in enumerate(params))
    call = f"tail call {ret} %f({args})"
    body = f"  {call}\n  ret void" if ret == "void" else f"  %r = {call}\n  ret {ret} %r"
    return (
        f"@{_POINTER}{name} = global ptr null\n"
        f"define {ret} @{name}({args}) {{\n"
        f"  %f = load ptr, ptr @{_POINTER}{name}\n{body}\n}}\n"
    )


def cfunc_ir(cfunc) -> tuple[str, str]:
    """``(ir, entry)``: the LLVM IR numba's JIT runs for the compiled ``cfunc``
    (``cfunc.inspect_llvm()``, optimized for the CPU numba targets) and the name of its
    entry point there."""
    return cfunc.inspect_llvm(), cfunc.native_name


def numba_target() -> tuple[str, str, int]:
    """``(cpu, features, opt)`` of numba's own JIT, as its config and ENABLE_AVX set them
    (numba is loaded: the cfunc was compiled)."""
    # here, not at the top: a process that only opens a library imports neither
    import llvmlite.binding as llvm
    from numba.core import config
    from numba.core.codegen import get_host_cpu_features

    features = get_host_cpu_features() if config.CPU_FEATURES is None else config.CPU_FEATURES
    return config.CPU_NAME or llvm.get_host_cpu_name(), features, int(config.OPT)


def host_target() -> tuple[str, str, int]:
    """``(cpu, features, opt)`` of this CPU at numba's default optimization level (3), read
    from llvmlite without importing numba: for IR optimized elsewhere (shipped)."""
    # here, not at the top: a process that only opens a library does not import it
    import llvmlite.binding as llvm

    try:
        features = llvm.get_host_cpu_features().flatten()
    except RuntimeError:  # llvmlite cannot read them here: the CPU's baseline
        features = ""
    return llvm.get_host_cpu_name(), features, 3


def build_library(ir: str, entry: str, library: Path, compiler: str, work_dir: Path,
                  target: tuple[str, str, int]) -> list[str]:  # fmt: skip
    """Compile the LLVM IR of a numba ``cfunc`` into the shared library ``library``.

    Parameters
    ----------
    ir : str
        The module's IR (:func:`cfunc_ir`, or shipped: :mod:`.shipped_loops`).
    entry : str
        The name of the cfunc's entry point in ``ir``: :data:`ENTRY` in the library.
    library : Path
        The ``.so`` to write (through ``work_dir``: the caller moves it into place).
    compiler : str
        The C compiler, used as the linker.
    work_dir : Path
        A folder for the object file.
    target : (str, str, int)
        CPU name, features and optimization level of the code generation
        (:func:`numba_target`, :func:`host_target`). Without fast-math they choose
        instructions, not results: the same IR gives the same bits on any of them.

    Returns
    -------
    list of str
        The runtime functions the library calls through pointers (for :func:`open_library`).
    """
    import llvmlite.binding as llvm

    llvm.initialize_native_target()
    llvm.initialize_native_asmprinter()
    module = llvm.parse_assembly(ir)
    module.get_function(entry).name = ENTRY
    runtime = sorted(
        (f.name, f.global_value_type)
        for f in module.functions
        if f.is_declaration and _runtime_prefix(f.name)
    )
    for name, _ in runtime:  # refused here, once, not at every open
        _address(name)
    if runtime:
        stubs = "".join(_trampoline(name, t) for name, t in runtime)
        module.link_in(llvm.parse_assembly(stubs))
    module.verify()
    cpu, features, opt = target
    machine = llvm.Target.from_triple(llvm.get_process_triple()).create_target_machine(
        cpu=cpu, features=features, opt=opt, reloc="pic", codemodel="default"
    )
    obj = work_dir / "loop.o"
    obj.write_bytes(machine.emit_object(module))
    # libm for sin, cos, pow ...; Python's own symbols are resolved by the process that
    # opens it, as for an extension module
    res = subprocess.run([compiler, "-shared", "-o", str(library), str(obj), "-lm"],
                         capture_output=True, text=True)  # fmt: skip
    if res.returncode != 0:
        raise OSError(f"linking the loop failed: {res.stderr.strip()[:500]}")
    return [name for name, _ in runtime]


def _runtime_module(name: str, folder: str):
    """numba's runtime extension module ``name``: numba's own when it is loaded, else loaded
    from its file without importing numba's package."""
    if name in sys.modules:
        return sys.modules[name]
    if name in _LOADED:
        return _LOADED[name]
    spec = importlib.util.find_spec("numba")  # finds the package, imports nothing
    if spec is None or spec.origin is None:
        raise ImportError("numba is not installed: its runtime is needed by the loop")
    base = Path(spec.origin).parent / folder
    stem = name.rsplit(".", 1)[-1]
    suffix = importlib.machinery.EXTENSION_SUFFIXES
    path = next((base / (stem + s) for s in suffix if (base / (stem + s)).is_file()), None)
    if path is None:
        raise ImportError(f"numba's runtime module {name} is not in {base}")
    loader = importlib.machinery.ExtensionFileLoader(name, str(path))
    module = importlib.util.module_from_spec(
        importlib.util.spec_from_file_location(name, path, loader=loader)
    )
    loader.exec_module(module)
    # Python files a single-phase extension under its name in sys.modules: taken out, or a
    # later ``import numba`` would find it there and never set it as the package's
    # attribute; numba's own import then loads the same shared object (one memory manager)
    if sys.modules.get(name) is module:
        del sys.modules[name]
    _LOADED[name] = module
    return module


def _address(name: str) -> int:
    """The address of numba's runtime function ``name`` (``NRT_...`` or ``numba_...``)."""
    prefix = _runtime_prefix(name)
    if prefix is None:
        raise ValueError(f"{name!r} is not a function of numba's runtime")
    helpers = _runtime_module(*RUNTIME[prefix]).c_helpers
    key = name[len(prefix) :]
    if key not in helpers:
        raise ImportError(f"numba's runtime has no {name} (another numba version?)")
    return helpers[key]


def open_library(library: Path, runtime: list[str], argtypes: list):
    """The entry point of a library :func:`build_library` wrote, its runtime pointers set:
    a ``ctypes`` function of ``argtypes`` (the cfunc's signature in ``ctypes`` types)."""
    lib = ctypes.CDLL(str(library))
    for name in runtime:
        ctypes.c_void_p.in_dll(lib, _POINTER + name).value = _address(name)
    fn = getattr(lib, ENTRY)
    fn.restype, fn.argtypes = None, argtypes
    return fn
