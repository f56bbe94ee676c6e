"""The built-in closed loops as LLVM IR, shipped in the package: a first run builds its
loop's library from it in about half a second (:func:`.kernel_cache.load_loop`) instead of
compiling the loop with numba (about 11 s of CPU on a 2-core AMD EPYC).

What is shipped (``loops/``): for each built-in system and its joint-loss variant
(``NAME+losses``, the benchmark's plant), the module of every built-in law with every
built-in disturbance (:func:`.kernel_cache.generated_text`), as the IR of its ``loop_c``
cfunc that numba optimizes for a generic CPU of this architecture (``NUMBA_CPU_NAME=generic``:
the same text on every machine), xz-compressed; and ``index.json``: the key each file serves
(:func:`.kernel_cache.library_key`: the module's text, the sources it is made of and the
library's entry point), the file's SHA-256, its entry point, and the versions it was made
with.

Used only where it is what numba would compile: the module's key is in the index and
this process runs the recorded numba, llvmlite, NumPy (major.minor), Python (major.minor),
platform and machine (:func:`environment`); anywhere else numba compiles, as without it. A
file is read only when its SHA-256 is the recorded one. The library built from it gives
numba's bits (tests/sim/test_shipped_loops.py): without fast-math the optimizer and the code
generator choose instructions, not results.

Made by ``python -m hsmc.sim.warmup --ship`` (:func:`.warmup.ship`), each module in a fresh
process, whenever the kernels' sources change; ``--check`` (CI) makes them again and compares,
and fails when the installed versions are not the recorded ones (``constraints.txt`` at the
repository's root installs them: the README's first command and CI use it).
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import lzma
import pickle
import platform
import re
import sys
from pathlib import Path

from .. import files

#: The shipped files and their index.
FOLDER = Path(__file__).resolve().parent / "loops"
INDEX = FOLDER / "index.json"
#: numba names a function specialized on another by that one's address (``function
#: plant_rhs at 0x7f...``, mangled): a number of its first appearance in the text instead,
#: so that the text is the same in every process (names only: no address is dereferenced)
_ADDRESS = re.compile(r"_20at_200x[0-9a-f]+_3e")
#: the cached module's name in its functions' names (``hsmc_loop_<key>``, the key over the
#: installed versions, Python's build among them: :func:`.kernel_cache.key_of`): zeros of
#: the same length instead, so that the text is the same wherever the versions agree
_MODULE = re.compile(r"hsmc_loop_[0-9a-f]{32}")
_MODULE_AS = "hsmc_loop_" + "0" * 32


def environment() -> dict:
    """What the IR depends on besides hsmc's sources, read without importing numba:
    ``{"numba", "llvmlite", "numpy", "python", "platform", "machine"}`` (NumPy's and
    Python's as major.minor)."""

    def version(package: str) -> str:
        try:
            return importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            return "missing"

    return {
        "numba": version("numba"),
        "llvmlite": version("llvmlite"),
        "numpy": ".".join(version("numpy").split(".")[:2]),
        "python": f"{sys.version_info.major}.{sys.version_info.minor}",
        "platform": sys.platform,
        "machine": platform.machine(),
    }


#: numba's pickled exception (class, arguments, where it is raised: a function, the path of
#: its file, a line), a constant of the IR named by the SHA-1 of its bytes
_PICKLE = re.compile(
    r"@\.const\.pickledata\.(?P<sha>[0-9a-f]{40}) = internal constant \[\d+ x i8\] "
    r'c"(?P<data>(?:[^"\\]|\\\\|\\[0-9A-F]{2})*)"'
)


def _bytes_of(text: str) -> bytes:
    """The bytes of an LLVM ``c"..."`` string (``\\XX`` a byte in hex, ``\\\\`` a backslash)."""
    out, i = bytearray(), 0
    while i < len(text):
        if text[i] == "\\":
            if text[i + 1] == "\\":
                out.append(0x5C)
                i += 2
                continue
            out.append(int(text[i + 1 : i + 3], 16))
            i += 3
        else:
            out += text[i].encode()
            i += 1
    return bytes(out)


def _text_of(data: bytes) -> str:
    """``data`` as LLVM prints a ``c"..."`` string."""
    return "".join(chr(b) if 32 <= b < 127 and b not in (0x22, 0x5C) else f"\\{b:02X}"
                   for b in data)  # fmt: skip


def _relative(obj, roots):
    """``obj`` (numba's exception tuple) with every absolute path in a folder of ``roots``
    made relative to it (``numba/np/arrayobj.py``)."""
    if isinstance(obj, tuple):
        return tuple(_relative(o, roots) for o in obj)
    if isinstance(obj, str) and obj.startswith("/"):
        # the deepest folder that holds it (site-packages, not a folder above it)
        found = [r for r in (r.rstrip("/") for r in roots) if r and obj.startswith(r + "/")]
        return obj[len(max(found, key=len)) + 1 :] if found else obj
    return obj


def _portable_pickles(ir: str, roots) -> str:
    """numba's pickled exceptions in ``ir`` with the path of the file that raises made
    relative (:func:`_relative`), renamed by their new SHA-1, their ``.sha1`` constants and
    the records that point at them (``picklebuf``, with the data's size) too.

    Unpickles what numba made in this process (:func:`.warmup.ship` calls it on the IR it
    just compiled), never anything read from disk."""
    renamed = {}

    def portable(m):
        data = _bytes_of(m.group("data"))
        obj = pickle.loads(data)  # noqa: S301 (numba's constant, made in this process)
        fixed = _relative(obj, roots)
        if fixed == obj:
            return m.group(0)
        new = pickle.dumps(fixed, protocol=data[1])  # numba's protocol (its second byte)
        sha = hashlib.sha1(new).hexdigest()  # noqa: S324 (numba's name for it, not security)
        renamed[m.group("sha")] = (sha, hashlib.sha1(new).digest(), len(new))  # noqa: S324
        return f'@.const.pickledata.{sha} = internal constant [{len(new)} x i8] c"{_text_of(new)}"'

    ir = _PICKLE.sub(portable, ir)
    for old, (sha, digest, size) in renamed.items():
        # the record numba raises from: the data's pointer and size, its SHA-1's pointer
        ir = re.sub(
            rf"@\.const\.picklebuf\.{old} = internal constant (.*?) \{{ ptr "
            rf"@\.const\.pickledata\.{old}, i32 \d+, ",
            lambda m, old=old, sha=sha, size=size: (
                f"@.const.picklebuf.{sha} = internal constant {m.group(1)} {{ ptr "
                f"@.const.pickledata.{old}, i32 {size}, "
            ),
            ir,
        )
        ir = re.sub(
            rf'(@\.const\.pickledata\.){old}\.sha1 = internal constant \[20 x i8\] c"[^"]*"',
            lambda m, sha=sha, digest=digest: (
                f'{m.group(1)}{sha}.sha1 = internal constant [20 x i8] c"{_text_of(digest)}"'
            ),
            ir,
        )
        ir = ir.replace(f"pickledata.{old}", f"pickledata.{sha}")
        ir = ir.replace(f"picklebuf.{old}", f"picklebuf.{sha}")
    return ir


def normalized(ir: str, roots=()) -> str:
    """``ir`` with the addresses in numba's names numbered (:data:`_ADDRESS`) and the
    module's name zeroed (:data:`_MODULE`): names only, the code is the same; with
    ``roots`` (the folders Python imports from), the paths in numba's pickled exceptions
    made relative to them (:func:`_portable_pickles`: where numba is installed)."""
    seen: dict[str, str] = {}
    ir = _ADDRESS.sub(lambda m: seen.setdefault(m.group(0), f"_20at_20{len(seen) + 1}_3e"), ir)
    ir = _MODULE.sub(_MODULE_AS, ir)
    return _portable_pickles(ir, roots) if roots else ir


def read_index() -> dict:
    """The index (``{"made_with": {...}, "loops": [...]}``); empty entries when there is
    none or it is not hsmc's."""
    try:
        index = files.read_json(INDEX, "the shipped loops' index")
    except ValueError:  # files.FileRefused: missing, not a regular file, too large, not JSON
        return {"made_with": {}, "loops": []}
    ok = (
        isinstance(index, dict)
        and isinstance(index.get("made_with"), dict)
        and isinstance(index.get("loops"), list)
        and all(isinstance(e, dict) for e in index["loops"])
    )
    return index if ok else {"made_with": {}, "loops": []}


def mismatch(made_with: dict) -> list[str]:
    """What differs between ``made_with`` and this process (:func:`environment`), one
    ``"numba 0.68.1 (made with 0.67.0)"`` each; empty when nothing does."""
    here = environment()
    return [f"{k} {here[k]} (made with {made_with.get(k)})" for k in here
            if made_with.get(k) != here[k]]  # fmt: skip


def read_ir(entry: dict) -> str | None:
    """The IR in the file of index entry ``entry``, or None: a name that is not a
    ``*.ll.xz`` of :data:`FOLDER`, a file unreadable, over :data:`~hsmc.files.CACHE_BYTES`
    (packed or unpacked: the largest is 85 kB packed, 0.96 MB unpacked) or not the one whose
    SHA-256 the entry records."""
    name = str(entry.get("file", ""))
    if Path(name).name != name or not name.endswith(".ll.xz"):
        return None  # a file of this folder only
    try:
        data = files.read_bytes(FOLDER / name, "shipped loop", files.CACHE_BYTES)
        if hashlib.sha256(data).hexdigest() != entry.get("sha256"):
            return None
        unpack = lzma.LZMADecompressor()
        ir = unpack.decompress(data, max_length=files.CACHE_BYTES)
        return ir.decode() if unpack.eof else None
    except (ValueError, lzma.LZMAError):  # files.FileRefused; not UTF-8
        return None


def find(key: str) -> tuple[str, str, str] | None:
    """``(ir, entry, label)`` shipped for the library of this key, or None: not
    shipped, made with other versions than this process runs (:func:`mismatch`), or its
    file refused by :func:`read_ir`."""
    index = read_index()
    entry = next((e for e in index["loops"] if e.get("key") == key), None)
    if entry is None or mismatch(index["made_with"]) or "entry" not in entry:
        return None
    ir = read_ir(entry)
    return None if ir is None else (ir, str(entry["entry"]), str(entry.get("label", "")))
