"""Atomic file writing: every file a run writes goes through here."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import numpy as np


def write_atomic(path: str | Path, write: Callable[[IO[bytes]], object]) -> Path:
    """Write a file through a temporary file in the same folder, then rename it into place.

    A reader never sees a half-written file, and an interrupted write leaves the previous
    version (or nothing) behind. The rename replaces a symbolic link at ``path`` instead of
    writing through it, and the file gets the permissions the user's umask gives.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        try:
            os.replace(tmp, path)
        except OSError as error:  # say the file asked for, not the temporary one
            raise type(error)(error.errno, error.strerror, str(path)) from error
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def jsonable(value: Any) -> Any:
    """Tuples to lists, recursively (dataclass fields hold tuples; JSON wants lists)."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [jsonable(v) for v in value]
    return value


def write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` as indented JSON, atomically."""
    text = json.dumps(data, indent=2, allow_nan=False) + "\n"
    return write_atomic(path, lambda handle: handle.write(text.encode()))


def write_npz(path: str | Path, arrays: dict[str, Any]) -> Path:
    """Write arrays to a compressed ``.npz``, atomically."""
    return write_atomic(path, lambda handle: np.savez_compressed(handle, **arrays))


def write_figure(path: str | Path, figure: Any, dpi: int = 120) -> Path:
    """Save a matplotlib figure as PNG, atomically.

    zlib level 1: a third less time per figure than the default 6 (0.21 against 0.32 s
    for a run's figure) for files about 15 % larger.
    """
    return write_atomic(path, lambda handle: figure.savefig(
        handle, format="png", dpi=dpi, pil_kwargs={"compress_level": 1}))
