"""Files written whole or not at all.

Everything the package writes (CSV, JSON, URDF, PNG plots and snapshots) goes
to a temporary file in the target's own directory, is flushed to disk, and is
then renamed over the target (``os.replace``, atomic on POSIX). A failure part
way (disk full, a file-size limit, Ctrl-C, a crash of the writer) leaves the
old file as it was and no half-written file: the temporary one is removed.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

from .errors import InputError


def _mode_for(target: Path) -> int:
    """Permissions of the new file: the old file's, else what open() would give."""
    try:
        return stat.S_IMODE(target.stat().st_mode)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], option: str = "path") -> Iterator[Path]:
    """A temporary path to write to; renamed onto ``path`` when the block succeeds.

    The temporary name ends with the target's suffix, so that writers which
    infer the format from the name (matplotlib, Chromium) still do.

    Raises:
        InputError: If :func:`check_writable` refuses the path, or the write
            fails (``option`` names the argument in the message).
    """
    target = check_writable(path, option)
    directory = target.resolve().parent
    try:
        handle, name = tempfile.mkstemp(
            prefix=f".{target.name}.", suffix=f".part{target.suffix}", dir=directory
        )
    except OSError as exc:
        raise InputError(option, str(path), f"a writable file path ({exc.strerror})") from None
    os.close(handle)
    partial = Path(name)
    try:
        yield partial
        with open(partial, "rb") as written:
            os.fsync(written.fileno())
        os.chmod(partial, _mode_for(target))
        os.replace(partial, target)
    except OSError as exc:
        raise InputError(option, str(path), f"a writable file path ({exc.strerror})") from None
    finally:
        with contextlib.suppress(OSError):
            partial.unlink()


def write_text(path: str | os.PathLike[str], text: str, option: str = "path") -> Path:
    """Write text to ``path`` whole or not at all; returns the path."""
    return write_bytes(path, text.encode(), option)


def write_bytes(path: str | os.PathLike[str], data: bytes, option: str = "path") -> Path:
    """Write bytes to ``path`` whole or not at all; returns the path."""
    with atomic_path(path, option) as partial:
        with open(partial, "wb") as out:
            out.write(data)
    return Path(path)


def check_writable(path: str | os.PathLike[str], option: str = "path") -> Path:
    """Fail before a long computation if ``path`` could not be written."""
    target = Path(path)
    if not target.resolve().parent.is_dir():
        raise InputError(option, str(path), "a file in an existing directory")
    if target.is_dir():
        raise InputError(option, str(path), "a file path, not a directory")
    if not os.access(target.resolve().parent, os.W_OK):
        raise InputError(option, str(path), "a file in a directory that can be written to")
    return target


def check_suffix(
    path: str | os.PathLike[str], suffixes: tuple[str, ...], option: str = "path"
) -> Path:
    """Fail early if ``path`` does not end with one of ``suffixes`` (e.g. ``(".png",)``)."""
    target = Path(path)
    if target.suffix.lower() not in suffixes:
        raise InputError(option, str(path), "a file name ending in " + " or ".join(suffixes))
    return target
