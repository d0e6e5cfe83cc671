"""Crash-safe file writes.

Every output file of fesnow is written to a temporary file in the destination directory, flushed
to disk (``fsync``) and then renamed onto its final name with :func:`os.replace`, which is atomic
on POSIX and on Windows when source and destination are on the same file system. A crash (power
loss, ``kill -9``, exception) therefore leaves at ``path`` either the complete old file or the
complete new one, never a half-written file. A failed write removes its temporary file.

Temporary names are ``.<name>.tmp-<pid>`` (hidden, same directory, so the rename never crosses a
file system). A stale temporary left by a process that was killed is harmless, and
:func:`sweep_stale` removes those of dead processes (``fesnow run`` does, in its run directory).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["atomic_path", "atomic_write_text", "atomic_write_json", "atomic_meshio_write", "fsync_dir", "sweep_stale", "temp_name"]


def temp_name(path: str | os.PathLike) -> Path:
    """The temporary path used for ``path``: ``<dir>/.<name>.tmp-<pid>``."""
    p = Path(path)
    return p.with_name(f".{p.name}.tmp-{os.getpid()}")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def sweep_stale(directory: str | os.PathLike) -> list[Path]:
    """Remove the temporaries ``.<name>.tmp-<pid>`` under ``directory`` whose process is gone (a killed
    writer's); returns what was removed. A live process's temporary (its write in progress) is kept."""
    gone = []
    for p in Path(directory).rglob(".*.tmp-*"):
        pid = p.name.rsplit(".tmp-", 1)[-1]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)) and p.is_file():
            try:
                p.unlink()
                gone.append(p)
            except OSError:
                pass
    return gone


def fsync_dir(directory: str | os.PathLike) -> None:
    """Flush a directory entry to disk (makes a rename durable). No-op where unsupported."""
    if os.name != "posix":
        return
    try:
        fd = os.open(os.fspath(directory), os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _fsync_file(path: Path) -> None:
    with open(path, "rb+") as f:
        os.fsync(f.fileno())


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path to write ``path`` through.

    The body must create the file at the yielded path (with any library: h5py, meshio, open).
    On normal exit the temporary file is fsync'ed and atomically renamed onto ``path``. If the body
    raises (any exception, ``KeyboardInterrupt`` included), the temporary file is removed, ``path``
    is left untouched and the exception propagates.

    >>> with atomic_path("out/result.h5") as tmp:
    ...     with h5py.File(tmp, "w") as f:
    ...         f["x"] = x
    """
    final = Path(path)
    if final.is_dir():
        raise IsADirectoryError(f"atomic_path: {final} is a directory")
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_name(final)
    if tmp.exists():  # stale leftover of a killed process with the same pid
        tmp.unlink()
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(
                f"atomic_path: the body did not create the temporary file {tmp} for {final}"
            )
        _fsync_file(tmp)
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    fsync_dir(final.parent)


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding=encoding, newline="") as f:
            f.write(text)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if isinstance(obj, (set, frozenset)):
        return sorted(obj)
    raise TypeError(f"object of type {type(obj).__name__} is not JSON serialisable")


def to_json(obj: Any, indent: int | None = 2) -> str:
    """JSON text of ``obj``; numpy scalars/arrays and paths are converted. NaN/inf are kept (as
    JSON extensions ``NaN``/``Infinity``, which Python's json module reads back)."""
    return json.dumps(obj, indent=indent, default=_json_default)


def atomic_write_json(path: str | os.PathLike, obj: Any, indent: int | None = 2) -> None:
    """Write ``obj`` as JSON to ``path`` atomically (numpy values converted to Python ones).

    The text is serialised before the file is touched, so an unserialisable object leaves
    ``path`` as it was."""
    text = to_json(obj, indent=indent) + "\n"
    atomic_write_text(path, text)


def atomic_meshio_write(path: str | os.PathLike, mesh) -> None:
    """Write a ``meshio.Mesh`` to ``path`` atomically (the format from the suffix, which the temporary
    file keeps, since meshio picks the format by it)."""
    import meshio

    p = Path(path)
    with atomic_path(p) as tmp:
        tmp2 = tmp.with_name(tmp.name + p.suffix)
        try:
            meshio.write(tmp2, mesh)
            os.replace(tmp2, tmp)
        finally:
            tmp2.unlink(missing_ok=True)


def link_tree(src: Path, dst: Path) -> None:
    """Hard-link (copy where links fail) every file of ``src`` into ``dst``. Outputs are replaced
    atomically (rename), never modified in place, so a linked file never changes under a run."""
    if dst.exists():
        shutil.rmtree(dst)
    for root, _dirs, files in os.walk(src):
        r = Path(root)
        t = dst / r.relative_to(src)
        t.mkdir(parents=True, exist_ok=True)
        for name in files:
            if ".tmp-" in name:
                continue
            try:
                os.link(r / name, t / name)
            except OSError:
                shutil.copy2(r / name, t / name)
