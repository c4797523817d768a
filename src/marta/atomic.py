"""The one file writer: readers see the old content or the new, never a mix.

Every file marta writes (run files, figures, videos, logs, reports, tuned gains) goes
through here: a temporary file created exclusively (random name) in the target's folder,
written, flushed, fsynced, then renamed over the final name, and the folder fsynced. A
symbolic link at the final name is therefore replaced, never followed, and a failed write
(an exception, a full disk, a failing encoder) leaves nothing under the final name.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _fsync_dir(folder: Path) -> None:
    dfd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(dfd)
    finally:
        os.close(dfd)


@contextmanager
def atomic_output(path: str | os.PathLike[str], suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a fresh temporary path beside `path`; rename it onto `path` if the block succeeds.

    For writers that want a file name rather than a file object (ffmpeg, matplotlib). The
    temporary file exists (empty, mode 0600) when the block starts; on any exception it is
    deleted and `path` is left as it was.

    Args:
        path: The final name (its folder is created).
        suffix: The temporary name's ending (some writers pick the format from it).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write `data` to `path` atomically (creating its folder) and return the path."""
    path = Path(path)
    with atomic_output(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
        f.flush()
    return path


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write `text` (UTF-8, newlines as given) to `path` atomically and return the path."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike[str], obj: object) -> Path:
    """Atomically write strict JSON (no NaN), indented, with a final newline."""
    return atomic_write_text(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")
