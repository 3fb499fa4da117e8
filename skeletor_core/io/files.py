"""Opening input files the same careful way for every reader.

An input must be a readable regular file: a folder, a FIFO (which blocks
until someone writes to it), a pipe from a process substitution or a
device is refused with a sentence saying so, never with "no such file" or
a hang.  JSON inputs (sketch sessions, pose files) are parsed with the
error classes of their format, whatever the text holds (deep nesting
included).
"""

from __future__ import annotations

import json
import math
import os
import reprlib
import stat

_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxdict, _SHORT.maxstring, _SHORT.maxother = 2, 4, 4, 40, 40


def short_repr(value) -> str:
    """``repr(value)`` cut to a few dozen characters, for a one-line message."""
    return _SHORT.repr(value)


def is_index(x, n: int) -> bool:
    """Whether ``x`` is an int (not a bool) indexing a list of ``n`` entries: what a
    glTF index field must be before it is used."""
    return not isinstance(x, bool) and isinstance(x, int) and 0 <= x < n


def finite_number(x) -> bool:
    """Whether a parsed JSON value is a finite number a float holds (not a bool, not an
    integer of hundreds of digits, which ``float()`` cannot take)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return False
    try:
        return math.isfinite(x)
    except OverflowError:  # an int beyond the float range
        return False


def check_input(path, error, what: str = "file") -> int:
    """Raise ``error`` unless ``path`` is an existing regular file; its size in bytes.

    Parameters
    ----------
    path : str or os.PathLike
    error : type
        The :class:`~skeletor_core.errors.SkeletorError` subclass to raise.
    what : str
        What the file should be, for the message ("mesh file", "sketch session").
    """
    path = os.fspath(path)
    name = os.path.basename(path) or path
    try:
        st = os.stat(path)  # stat never blocks, even on a FIFO
    except FileNotFoundError:
        raise error(f"{name}: no such file") from None
    except OSError as exc:
        raise error(f"{name}: cannot read the file ({exc.strerror})") from None
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{name}: is a folder, not a {what}")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{path}: is not a regular file (a pipe, a FIFO or a device, as a "
                    f"process substitution gives); copy it to a file and give that "
                    "file's path")
    return int(st.st_size)


def is_regular_file(path) -> bool:
    """Whether ``path`` is an existing regular file (after links), without opening it: a
    FIFO blocks an open, and a device (``/dev/zero``) never ends a read."""
    try:
        return stat.S_ISREG(os.stat(path).st_mode)
    except (OSError, ValueError):
        return False


def read_json(path, error, what: str = "file"):
    """The parsed JSON of ``path``; every problem raised as ``error`` naming the file."""
    path = os.fspath(path)
    name = os.path.basename(path) or path
    check_input(path, error, what)
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{name}: not a text file in UTF-8 (byte {exc.start})") from None
    except OSError as exc:
        raise error(f"{name}: cannot read the file ({exc.strerror})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"{name}: not valid JSON (line {exc.lineno}, column {exc.colno}: "
                    f"{exc.msg})") from None
    except RecursionError:
        raise error(f"{name}: the JSON is nested too deeply to be a {what}") from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise error(f"{name}: not valid JSON ({exc})") from None
