"""Reading the files hsmc parses, safely: one reader for every file a user may hand it.

A file named by a user (``--gains FILE``, ``simulate --from FILE``) or found in a folder a
user may write to (a sweep store's ``zarr.json``) can be anything: a FIFO (reading blocks
forever), a device (``/dev/zero`` never ends), a folder, a symlink to one of those, a huge
file, or JSON built to break a parser (arrays nested thousands deep: ``RecursionError``;
a 400-digit integer: ``OverflowError`` when it becomes a float). So:

- :func:`read_bytes` opens the file without blocking, refuses anything but a regular file
  (the symlink's target is what is checked, on the open descriptor), and checks the size
  bound with ``fstat`` *before* reading a byte, then reads at most that many bytes;
- :func:`read_json` parses it with a nesting-depth limit checked before the parser runs,
  integer literals of at most :data:`MAX_INT_DIGITS` digits, finite floats only and no
  ``NaN`` / ``Infinity``.

Every refusal is a :class:`FileRefused` (a ``ValueError``) whose message names the file and
what is accepted. This module imports nothing of hsmc: every layer may use it.
"""

from __future__ import annotations

import json
import math
import os
import re
import stat
from pathlib import Path

#: Default size bound [bytes] of a file hsmc parses (a gains file or a result is a few kB).
MAX_BYTES = 1_000_000
#: Deepest nesting of arrays and objects :func:`read_json` accepts (hsmc's files use 4).
MAX_DEPTH = 32
#: Size bound [bytes] of a cache entry (a card or a derivation is 5-15 kB).
CACHE_BYTES = 8_000_000
#: Most digits of an integer literal (2**64 has 20): a longer one is no count hsmc uses
#: and overflows a float.
MAX_INT_DIGITS = 20

_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_NOT_BRACKET = re.compile(r"[^\[\]{}]+")


class FileRefused(ValueError):
    """A file hsmc will not read or parse; the message names it and the reason."""


def _kind(mode: int) -> str:
    for test, name in (
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "not a regular file"


def read_bytes(path, what: str = "file", max_bytes: int = MAX_BYTES) -> bytes:
    """The bytes of the regular file ``path``, at most ``max_bytes`` of them.

    Parameters
    ----------
    path : str or Path
        The file; a symlink is followed and its target checked.
    what : str
        How messages name the file (``"--gains"``, ``"--from"`` ...).
    max_bytes : int
        Size bound, checked on the open file before anything is read.

    Raises
    ------
    FileRefused
        A missing or unreadable path, anything but a regular file (folder, FIFO, device,
        socket), a file larger than ``max_bytes``.
    """
    name = f"{what} {str(path)!r}"
    try:
        # stat first: a device or FIFO is refused before it is even opened
        mode = os.stat(path).st_mode
        if not stat.S_ISREG(mode):
            raise FileRefused(f"{name} is {_kind(mode)}; give a regular file")
        # O_NONBLOCK: should the path become a FIFO after the stat, open does not wait
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileRefused:
        raise
    except (OSError, ValueError) as e:
        reason = getattr(e, "strerror", None) or str(e)
        raise FileRefused(f"{name}: cannot read it ({reason})") from None
    try:
        st = os.fstat(fd)  # what was opened, whatever the path points to now
        if not stat.S_ISREG(st.st_mode):
            raise FileRefused(f"{name} is {_kind(st.st_mode)}; give a regular file")
        if st.st_size > max_bytes:
            raise FileRefused(
                f"{name} is {st.st_size} bytes, more than the {max_bytes} accepted for it"
            )
        with os.fdopen(fd, "rb", closefd=True) as fh:
            fd = -1
            data = fh.read(max_bytes + 1)
    except OSError as e:
        raise FileRefused(f"{name}: cannot read it ({e.strerror or e})") from None
    finally:
        if fd >= 0:
            os.close(fd)
    if len(data) > max_bytes:  # it grew after the fstat
        raise FileRefused(f"{name} holds more than the {max_bytes} bytes accepted for it")
    return data


def read_text(path, what: str = "file", max_bytes: int = MAX_BYTES) -> str:
    """:func:`read_bytes` decoded as UTF-8 (:class:`FileRefused` if it is not)."""
    data = read_bytes(path, what, max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise FileRefused(
            f"{what} {str(path)!r} is not UTF-8 text (byte {e.start}); give a JSON file"
        ) from None


def depth(text: str) -> int:
    """The deepest nesting of ``[`` / ``{`` in the JSON ``text`` (brackets inside strings
    do not count); computed without a parser, so it cannot recurse."""
    brackets = _NOT_BRACKET.sub("", _STRING.sub("", text))
    deepest = level = 0
    for c in brackets:
        if c in "[{":
            level += 1
            deepest = max(deepest, level)
        else:
            level -= 1
    return deepest


def loads(text: str, what: str = "file", max_depth: int = MAX_DEPTH):
    """Parse the JSON ``text`` within the limits of this module (see its docstring).

    Raises
    ------
    FileRefused
        Not JSON, nested deeper than ``max_depth``, an integer literal of more than
        :data:`MAX_INT_DIGITS` digits, a float literal that overflows, ``NaN`` /
        ``Infinity``.
    """
    d = depth(text)
    if d > max_depth:
        raise FileRefused(
            f"{what}: arrays and objects nested {d} deep, more than the {max_depth} accepted"
        )

    def parse_int(s: str) -> int:
        digits = len(s.lstrip("-"))
        if digits > MAX_INT_DIGITS:
            raise FileRefused(
                f"{what}: an integer of {digits} digits; at most {MAX_INT_DIGITS} are accepted"
            )
        return int(s)

    def parse_float(s: str) -> float:
        v = float(s)
        if not math.isfinite(v):
            shown = s if len(s) <= 24 else s[:20] + "..."
            raise FileRefused(f"{what}: the number {shown} overflows double precision")
        return v

    def parse_constant(s: str):
        raise FileRefused(f"{what}: {s} is not a finite number (JSON has no {s})")

    try:
        return json.loads(
            text, parse_int=parse_int, parse_float=parse_float, parse_constant=parse_constant
        )
    except json.JSONDecodeError as e:
        raise FileRefused(f"{what} is not JSON: {e.msg} at line {e.lineno}") from None
    except RecursionError:  # cannot happen within max_depth; kept as a clear error anyway
        raise FileRefused(f"{what}: nested too deep to parse") from None


def read_json(path, what: str = "file", max_bytes: int = MAX_BYTES, max_depth: int = MAX_DEPTH):
    """The JSON document of the regular file ``path``: :func:`read_text` then :func:`loads`,
    messages naming ``what`` and the path."""
    return loads(read_text(path, what, max_bytes), f"{what} {str(Path(path))!r}", max_depth)
