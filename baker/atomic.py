"""Atomic writes: a file or a folder is replaced whole or not at all.

Each is written under a temporary name beside its target (the same folder, so the same file
system) and renamed over it, which POSIX makes atomic: a reader sees the old version or the whole
new one, and a failure (a full disk, an exception, a crash) leaves the old one as it was.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path


def write_file(path: Path, write: Callable[[Path], None], durable: bool = False) -> Path:
    """write(tmp) fills a temporary sibling of path, which then replaces path (os.replace) -> path.

    The temporary keeps path's suffix (writers that read the format from the name, numpy's save
    and savez among them, write the same bytes) and the process id (two processes may write one
    path at once). durable: fsync the file before the rename (a power cut then leaves the old
    file or the new one, not an empty one). On any exception the temporary is removed and the
    exception propagates; path is untouched. The file gets the usual mode of a new file."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        write(tmp)
        if durable:
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass  # an unwritable folder: there is nothing to remove
        raise
    return path


def write_files(writers: dict[Path, Callable[[Path], None]]) -> list[Path]:
    """Several files that belong together (a shot's PNG and EXR): every writer fills a temporary
    sibling of its path first, and only when all have been written are they renamed over their
    paths; a failure before that (a full disk) leaves every old file as it was -> the paths."""
    staged = {Path(p): Path(p).with_name(f".{Path(p).stem}.{os.getpid()}.tmp{Path(p).suffix}") for p in writers}
    try:
        for path, write in writers.items():
            write(staged[Path(path)])
        for path, tmp in staged.items():
            os.replace(tmp, path)
    finally:
        for tmp in staged.values():
            try:
                tmp.unlink(missing_ok=True)
            except OSError:
                pass  # an unwritable folder: there is nothing to remove
    return list(staged)


def write_bytes(path: Path, data: bytes, durable: bool = False) -> Path:
    """`data` as the whole new content of path (write_file) -> path."""
    return write_file(path, lambda tmp: tmp.write_bytes(data), durable)


def write_text(path: Path, text: str, durable: bool = False) -> Path:
    """`text`, UTF-8, as the whole new content of path (write_file) -> path."""
    return write_file(path, lambda tmp: tmp.write_text(text, encoding="utf-8"), durable)


def write_folder(folder: Path, fill: Callable[[Path], None], marker: str) -> None:
    """fill(tmp) writes a temporary sibling folder, which then takes folder's place.

    The swap is two renames: folder -> NAME.old, tmp -> folder, then NAME.old is removed. A
    failure before it (fill raising, a full disk) removes tmp and leaves folder as it was; a crash
    between the two renames leaves NAME.old alone, which recover_folder (every reader and writer
    calls it first) puts back. marker: a file that every complete folder holds (fill writes it
    last); recover_folder removes NAME.old only beside a folder that holds it. The folder gets a
    folder's usual mode (mkdtemp's 0700 would outlive the rename)."""
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    recover_folder(folder, marker)
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}.tmp-", dir=folder.parent))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)
    try:
        fill(tmp)
        old = _old(folder)
        if folder.exists():
            os.rename(folder, old)
        os.rename(tmp, folder)
        if old.exists():
            shutil.rmtree(old)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        recover_folder(folder, marker)  # a failed rename into place: the previous folder back where it was
        raise


def _old(folder: Path) -> Path:
    return folder.with_name(folder.name + ".old")


def recover_folder(folder: Path, marker: str) -> None:
    """Finish or undo a swap that a crash interrupted (write_folder): NAME.old without NAME is the
    previous folder, put back; NAME.old beside a NAME that holds `marker` is the replaced one,
    removed. In a place that cannot be written, nothing changes."""
    folder = Path(folder)
    old = _old(folder)
    try:
        if old.is_dir() and not folder.exists():
            os.rename(old, folder)
        elif old.is_dir() and (folder / marker).is_file():
            shutil.rmtree(old)
    except OSError:
        pass  # a read-only place: read what is there
