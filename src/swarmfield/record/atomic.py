"""Atomic file writes: write aside, flush to disk, then rename into place.

A reader (or a process restarted after SIGKILL) sees either the old file or the complete new
one, never a partial file. Temporary files start with ``.`` so that ``pyarrow.dataset`` (which
ignores names starting with ``.`` or ``_``) never picks them up; they end in ``.tmp``.

A full disk (``ENOSPC``, or ``EDQUOT`` for a quota) raises :class:`DiskFullError` naming the
file; the temporary file is removed and the previous version of the target stays in place.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

_FULL = (errno.ENOSPC, errno.EDQUOT)


class DiskFullError(OSError):
    """No space left on the device; everything committed before stays intact."""

    def __init__(self, message: str, filename: str | os.PathLike[str] | None = None) -> None:
        super().__init__(errno.ENOSPC, message)
        self.message = message
        self.filename = None if filename is None else str(filename)

    def __str__(self) -> str:
        return self.message

    def __reduce__(self):  # picklable (a sweep sends errors between processes)
        return (type(self), (self.message, self.filename))


def is_disk_full(exc: BaseException) -> bool:
    """True for an OSError that means the disk (or the quota) is full."""
    if isinstance(exc, DiskFullError):
        return True
    if not isinstance(exc, OSError):
        return False
    text = str(exc)
    return exc.errno in _FULL or "No space left on device" in text or "quota exceeded" in text


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def temp_name(target: Path) -> Path:
    """The temporary name a write to ``target`` uses (a dot-file beside it)."""
    return target.with_name(f".{target.name}.{os.getpid()}.tmp")


def atomic_write(path: str | Path, write: Callable[[Path], None]) -> None:
    """Call ``write(tmp_path)`` and move the result to ``path`` atomically."""
    target = Path(path)
    tmp = temp_name(target)
    try:
        write(tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if is_disk_full(exc) and not isinstance(exc, DiskFullError):
            raise DiskFullError(f"disk full while writing {target}", target) from exc
        raise
    _fsync_dir(target.parent)


def _write_bytes(path: Path, data: bytes) -> None:
    with open(path, "wb") as fh:
        fh.write(data)
        fh.flush()


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    atomic_write(path, lambda p: _write_bytes(p, data))


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | Path, obj: Any) -> None:
    """Write ``obj`` as indented JSON to ``path`` atomically (NaN/inf as null)."""
    text = json.dumps(_clean(obj), indent=2, sort_keys=False, allow_nan=False) + "\n"
    atomic_write_text(path, text)


def _clean(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if obj == obj and obj not in (float("inf"), float("-inf")) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if getattr(obj, "ndim", None) == 0 and hasattr(obj, "item"):  # numpy scalars
        return _clean(obj.item())
    return obj


def sha256_bytes(data: bytes) -> str:
    """Hex SHA-256 of ``data``."""
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
