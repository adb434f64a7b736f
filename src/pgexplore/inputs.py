"""The file side of the input boundary: what a path names, checked before anything is opened.

Every file a command reads (an MDP file, a config, a sweep) goes through ``read_bytes`` or
``read_text``: a path that is not a regular file (a FIFO, a device, a directory) is refused
before it is opened, so reading never blocks; a file over ``MAX_INPUT_BYTES`` is refused
before it is read (``PGEXPLORE_MAX_INPUT_BYTES`` lifts the cap, in bytes); an OS error names
the path and its reason. ``kind`` tells a spec string from a path without raising on a name
the OS cannot take (one over 255 bytes, a loop of links). A document nested beyond what the
parser's recursion allows (about 1,000 levels) is refused by the readers that parse it
(``RecursionError`` caught there, naming the file).
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

# Input files above this size are refused before they are read (2 GiB: a dense kernel of
# about 10,000 states x 10 actions in JSON is 1-2 GiB; larger MDPs belong in .npz or lists).
MAX_INPUT_BYTES = 2 << 30


def max_input_bytes() -> int:
    """The size cap on input files: ``PGEXPLORE_MAX_INPUT_BYTES`` if set (bytes), else
    ``MAX_INPUT_BYTES``."""
    text = os.environ.get("PGEXPLORE_MAX_INPUT_BYTES", "")
    return int(text) if text.isdigit() else MAX_INPUT_BYTES


MISSING = (errno.ENOENT, errno.ENAMETOOLONG, errno.ELOOP, errno.ENOTDIR, errno.EINVAL)


def kind(path: str | os.PathLike) -> str:
    """``"file"`` (a regular file, links followed), ``"missing"`` (nothing there, or a name no
    file can have: too long, a link loop, a parent that is not a directory, a NUL byte),
    ``"other"`` (a directory, FIFO, socket or device) or ``"unreadable"`` (any other OS
    error, e.g. a directory without search permission). Never raises."""
    try:
        mode = os.stat(path).st_mode
    except OSError as exc:
        return "missing" if exc.errno in MISSING else "unreadable"
    except ValueError:  # an embedded NUL byte
        return "missing"
    return "file" if stat.S_ISREG(mode) else "other"


def _describe(path: Path) -> str:
    mode = os.stat(path).st_mode
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device")):
        if test(mode):
            return name
    return "not a regular file"


def checked(path: str | os.PathLike, error: type[Exception], what: str = "file") -> Path:
    """``path`` as a Path if it is a regular file within the size cap; else ``error`` naming
    the path and what is wrong (missing, a FIFO or directory, too large, unreadable)."""
    path = Path(path)
    found = kind(path)
    if found == "unreadable":
        try:
            os.stat(path)
        except OSError as exc:
            raise error(f"cannot read {path}: {exc.strerror}") from None
    if found == "missing":
        raise error(f"no such {what}: {path}")
    if found == "other":
        raise error(f"{path} is {_describe(path)}, not a regular file: give a {what}")
    size, cap = path.stat().st_size, max_input_bytes()
    if size > cap:
        raise error(f"{path} is {size:,} bytes, over the input cap of {cap:,} "
                    "(set PGEXPLORE_MAX_INPUT_BYTES to lift it)")
    return path


def read_bytes(path: str | os.PathLike, error: type[Exception], what: str = "file") -> bytes:
    path = checked(path, error, what)
    try:
        return path.read_bytes()
    except OSError as exc:
        raise error(f"cannot read {path}: {exc.strerror}") from None


def read_text(path: str | os.PathLike, error: type[Exception], what: str = "file") -> str:
    """The file's text as UTF-8 (``checked`` first); bytes that are not UTF-8 are refused
    naming the file."""
    data = read_bytes(path, error, what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"cannot read {path}: not UTF-8 text ({exc.reason} at byte "
                    f"{exc.start})") from None
