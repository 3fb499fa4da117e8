"""Write a file whole or not at all.

Every writer of the core goes through :func:`atomic_write` (or
:func:`atomic_path`): the data goes to a temporary file in the target's own
folder (so the final rename stays on one file system and is atomic), which
replaces the target only once it is complete.  A write interrupted by an
exception (a bad value, a full disk, Ctrl-C) leaves no file behind and an
existing target untouched; a process killed mid-write leaves at most a
hidden ``.NAME.*.tmp`` file, never a truncated target.  Inside :func:`staged` the renames wait until the block ends
without an error, so a command that writes several outputs writes all of
them or none (``skeletor-rig --report --out --posed``).

Writers that format the file themselves use :func:`atomic_write` (a file
object); libraries that can only write to a file name use
:func:`atomic_path` (a temporary name with the target's extension).
"""

from __future__ import annotations

import contextvars
import os
import tempfile
from contextlib import contextmanager

from ..errors import OutputError

__all__ = ["atomic_path", "atomic_write", "check_writable", "staged"]

#: The renames that wait for the end of the innermost :func:`staged` block.
_PENDING: contextvars.ContextVar = contextvars.ContextVar("skeletor_pending_renames",
                                                          default=None)


def _umask() -> int:
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # no other portable way to read it
    os.umask(mask)
    return mask


def _unlink(path: str) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _temporary(path: str) -> str:
    """Create an empty temporary file beside ``path`` (same folder, same extension)."""
    folder = os.path.dirname(os.path.abspath(path))
    root, ext = os.path.splitext(os.path.basename(path))
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{root}.", suffix=f".tmp{ext}", dir=folder)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write the file ({_reason(exc)})") from None
    os.close(fd)
    return tmp


def _replace(tmp: str, path: str) -> None:
    try:
        # mkstemp makes the file private (0600); give it the mode a new file gets
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as exc:
        _unlink(tmp)
        raise OutputError(f"{path}: cannot write the file ({_reason(exc)})") from None


def check_writable(path, what: str = "output") -> None:
    """Raise :class:`OutputError` now if ``path`` could not be written later.

    The folder must exist and take a new file (tried for real: a temporary
    file is made and removed), and ``path`` itself must not be a directory
    or another non-regular file (a device or a pipe is not replaced).
    """
    path = os.fspath(path)
    label = f"{what} {path}"
    if os.path.isdir(path):
        raise OutputError(f"{label}: is a folder, not a file name")
    if os.path.lexists(path) and not os.path.isfile(path):
        raise OutputError(f"{label}: exists and is not a regular file (a device, a pipe or a "
                          "broken link); give another name")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        shown = os.path.dirname(path) or folder
        if os.path.exists(folder):
            raise OutputError(f"{label}: {shown} is a file, not a folder")
        raise OutputError(f"{label}: the folder {shown} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".skeletor-check.", dir=folder)
    except OSError as exc:
        raise OutputError(f"{label}: cannot write in that folder ({_reason(exc)})") from None
    os.close(fd)
    _unlink(tmp)


@contextmanager
def atomic_path(path):
    """A temporary file name beside ``path``; renamed to ``path`` if the block succeeds.

    The temporary file exists (empty) when the block starts and has the
    target's extension, so a library that picks its format by extension
    writes the right one.  On an exception it is removed and ``path`` is
    left as it was.

    Raises
    ------
    OutputError
        The folder does not take the file, or the rename fails; the message
        names ``path``, never the temporary name.
    """
    path = os.fspath(path)
    if os.path.islink(path):
        # replace the file the link points to, not the link
        path = os.path.realpath(path)
    tmp = _temporary(path)
    try:
        yield tmp
        try:
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        except OSError as exc:
            raise OutputError(f"{path}: cannot write the file ({_reason(exc)})") from None
    except OSError as exc:
        _unlink(tmp)
        raise OutputError(f"{path}: cannot write the file ({_reason(exc)})") from None
    except BaseException:
        _unlink(tmp)
        raise
    pending = _PENDING.get()
    if pending is not None:
        pending.append((tmp, path))
    else:
        _replace(tmp, path)


@contextmanager
def atomic_write(path, mode: str = "w", encoding: str | None = None, newline: str | None = None):
    """Open a temporary file beside ``path``; on a clean exit, rename it to ``path``.

    Parameters
    ----------
    path : str or os.PathLike
        The file to create or replace.
    mode : {"w", "wb"}
        Text or binary.
    encoding, newline : str, optional
        As for :func:`open`, text mode only (default encoding UTF-8).

    Yields
    ------
    file object
        Write the whole content to it inside the ``with`` block.

    Raises
    ------
    OutputError
        See :func:`atomic_path`.
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    kwargs = {} if mode == "wb" else {"encoding": encoding or "utf-8", "newline": newline}
    with atomic_path(path) as tmp, open(tmp, mode, **kwargs) as fh:
        yield fh


@contextmanager
def staged():
    """Hold back the renames of every atomic write in the block until it ends.

    If the block raises, every file it wrote is removed and no target is
    touched; otherwise they are renamed into place in the order written.
    Inside another ``staged`` block the renames wait for the outer one.
    """
    if _PENDING.get() is not None:
        yield
        return
    pending: list = []
    token = _PENDING.set(pending)
    try:
        yield
    except BaseException:
        for tmp, _ in pending:
            _unlink(tmp)
        raise
    finally:
        _PENDING.reset(token)
    for i, (tmp, path) in enumerate(pending):
        try:
            _replace(tmp, path)
        except BaseException:
            for later, _ in pending[i + 1:]:
                _unlink(later)
            raise
