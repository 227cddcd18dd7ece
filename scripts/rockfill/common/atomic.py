"""Atomic file writes: a temporary file in the same folder, then a rename, so an interrupted
run never leaves a half-written file."""
from __future__ import annotations

import os
import tempfile
from typing import Any


def atomic_write_bytes(path: str | os.PathLike, data: bytes, mode: int = 0o644) -> None:
    """Write data to path atomically (a temporary file in its folder, fsync, rename), with permissions `mode`."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Write text to path atomically, as UTF-8."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_savefig(fig: Any, path: str, **kw: Any) -> None:
    """Save a matplotlib figure atomically, in the format of the path's extension (default png)."""
    import io
    buf = io.BytesIO()
    fig.savefig(buf, format=os.path.splitext(path)[1][1:] or "png", **kw)
    atomic_write_bytes(path, buf.getvalue())
