"""Writing output files: atomically, and never over what is already there unless asked."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write `data` to `path` through a temporary file in the same folder and a rename, so a
    reader never sees a half-written file and an interrupted write leaves nothing behind."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.chmod(tmp, _file_mode(path))  # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _file_mode(path: Path) -> int:
    """The existing file's mode, else 0666 less the umask (what open() would give)."""
    if path.exists():
        return path.stat().st_mode & 0o777
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """`atomic_write_bytes` for UTF-8 text."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def check_writable(paths, *, force: bool) -> None:
    """FileExistsError naming the first of `paths` that exists, unless `force`.

    `paths` is an iterable of paths (a single str or Path is refused: it would be read as its
    characters or parts); `force` must be True or False. ValueError otherwise, and for a path that
    no `force` makes writable: an existing directory, or one under an existing non-directory.
    """
    if not isinstance(force, bool):
        raise ValueError(f"force must be True or False, got {force!r}")
    if isinstance(paths, (str, bytes, os.PathLike)):
        raise ValueError(f"paths must be an iterable of paths (wrap a single path in a list), got {paths!r}")
    try:
        paths = list(paths)
    except TypeError:
        raise ValueError(f"paths must be an iterable of paths, got {paths!r}") from None
    for path in paths:
        if not isinstance(path, (str, os.PathLike)):
            raise ValueError(f"paths must hold str or os.PathLike paths, got {path!r}")
        # What --force cannot fix, refused before anything is written: a folder in the file's place,
        # or an ancestor that is a file (the write would fail half-way through a command's outputs).
        target = Path(path)
        if target.is_dir():
            raise ValueError(f"{path} is a directory; give a file path")
        for parent in target.parents:
            if parent.exists():
                if not parent.is_dir():
                    raise ValueError(f"{path} cannot be written: {parent} exists and is not a directory")
                break
    if force:
        return
    for path in paths:
        if Path(path).exists():
            raise FileExistsError(f"{path} exists; pass --force to overwrite it")
