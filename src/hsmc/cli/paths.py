"""Output paths checked before any computation: a command that would fail to write its
results fails at once (exit 2, the path and the reason), not after the run.

Nothing is created here (but by :func:`results_dir`, which makes the folder it checked):
the checks only look (a missing folder is an error, not made).

The rule for files (every ``--out``, ``--plot`` and export of every command): an existing
path is replaced only with ``--overwrite`` (a file hsmc wrote before or not: the command
cannot tell a user's ``run.png`` from its own), and never when it is not a regular file
(a FIFO or a device: writing would block or go nowhere) or a folder. For folders:
``--overwrite`` replaces only hsmc's own files in them (and an hsmc sweep store), never
anything else.
"""

from __future__ import annotations

import os
from pathlib import Path

from ._app import fail

#: Suffixes matplotlib writes (``savefig``) that the commands accept for ``--plot``.
FIGURE_SUFFIXES = (".png", ".svg", ".pdf", ".jpg", ".jpeg", ".eps", ".ps", ".tif", ".tiff")


def _writable_dir(folder: Path, option: str, path) -> None:
    if not folder.exists():
        fail(f"{option} {str(path)!r}: the folder {str(folder)!r} does not exist")
    if not folder.is_dir():
        fail(f"{option} {str(path)!r}: {str(folder)!r} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        fail(f"{option} {str(path)!r}: the folder {str(folder)!r} is not writable")


def _taken(p: Path, option: str, path, overwrite: bool) -> None:
    """Refuse the existing ``p`` unless ``overwrite``, and a non-regular one always."""
    if not (p.exists() or p.is_symlink()):
        return
    if p.is_dir():
        fail(f"{option} {str(path)!r} is a folder; give a file name")
    if not p.is_file():
        fail(f"{option} {str(path)!r} exists and is not a regular file; hsmc writes none there")
    if not overwrite:
        fail(f"{option} {str(path)!r} exists; give --overwrite to replace it")
    if not os.access(p, os.W_OK):
        fail(f"{option} {str(path)!r} exists and is not writable")


def output_file(
    path, option: str, suffixes: tuple[str, ...] | None = None, *, overwrite: bool = False
) -> Path | None:
    """Check that ``path`` can be written as a file; returns it as a Path (None stays None).

    Refused (exit 2): an existing directory, a missing or read-only parent folder, an
    existing file unless ``overwrite`` (and then one that is not writable, or not a regular
    file), a suffix outside ``suffixes`` when given.
    """
    if path is None:
        return None
    p = Path(path)
    if str(path) == "" or p.name in ("", ".", ".."):
        fail(f"{option} {str(path)!r} is not a file name")
    if p.is_dir():
        fail(f"{option} {str(path)!r} is a folder; give a file name")
    if suffixes is not None and p.suffix.lower() not in suffixes:
        fail(f"{option} {str(path)!r}: the suffix must be one of {', '.join(suffixes)}")
    _writable_dir(p.parent if str(p.parent) else Path("."), option, path)
    _taken(p, option, path, overwrite)
    return p


def output_dir(path, option: str = "--out", *, must_be_new: bool = False) -> Path:
    """Check that ``path`` is, or can be made as, a writable folder; returns it as a Path.

    Refused (exit 2): an existing file (or a file where a parent folder should be), a
    read-only folder or nearest existing ancestor, and with ``must_be_new`` any existing
    path.
    """
    p = Path(path)
    if str(path) == "":
        fail(f"{option} is empty; give a folder")
    if p.exists():
        if must_be_new:
            fail(f"{option} {str(path)!r} exists")
        if not p.is_dir():
            fail(f"{option} {str(path)!r} is a file; give a folder")
        if not os.access(p, os.W_OK | os.X_OK):
            fail(f"{option} {str(path)!r} is not writable")
        return p
    # folders are made with their parents: the nearest existing ancestor must be writable
    ancestor = p.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    _writable_dir(ancestor, option, path)
    return p


def results_dir(path, files, overwrite: bool, option: str = "--out") -> Path:
    """``output_dir`` for a command that writes the named ``files`` into ``path``: none of
    them may exist there unless ``overwrite`` (nor be anything but a regular file); the
    folder is made. Checked before any work.
    """
    p = output_dir(path, option)
    taken = [name for name in files if (p / name).exists() or (p / name).is_symlink()]
    odd = [name for name in taken if not (p / name).is_file()]
    if odd:
        fail(
            f"{option} {str(path)!r} holds {', '.join(odd)}, which is not a regular file; "
            "hsmc writes none there"
        )
    if taken and not overwrite:
        fail(
            f"{option} {str(path)!r} already holds {', '.join(taken)}; "
            "give --overwrite to replace them"
        )
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        fail(f"cannot write the results to {option} {str(path)!r}: {e}")
    return p


def distinct(*paths) -> None:
    """Refuse two outputs of one command onto the same file."""
    seen = {}
    for option, path in paths:
        if path is None:
            continue
        key = os.path.abspath(str(path))
        if key in seen:
            fail(f"{seen[key]} and {option} name the same file {str(path)!r}")
        seen[key] = option
