"""Atomic file output: nothing spinlin writes is ever left half-written.

Every file is written to a temporary file in the destination's own directory (so the final
``os.replace`` is a rename within one file system, atomic on POSIX and Windows), flushed and
``fsync``-ed, then renamed over the destination.  If anything fails before the rename (disk full,
file-size limit, an exception while rendering) the temporary file is removed and a file already at
the destination keeps its old bytes.

:class:`AtomicFiles` stages several files and renames them only when all were written
(``spinlin simulate --out R.npz --figure F.png`` writes both or neither); directories it had to
create are removed again when it discards.  :func:`atomic_open`, :func:`atomic_write_text` and
:func:`atomic_write_bytes` are the one-file forms.

Temporary files are named ``.<name>.<random>.spinlin-tmp`` (hidden, recognisable); a new file gets
the permissions an ordinary ``open(path, "w")`` would give it (``0o666`` minus the umask), a
replaced file keeps its mode.  This is a base module (standard library only): every layer may
import it.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import IO

__all__ = ["TMP_SUFFIX", "AtomicFiles", "atomic_open", "atomic_write_bytes", "atomic_write_text"]

#: Suffix of the temporary files (``.<name>.<8 hex digits>.spinlin-tmp`` next to the destination).
TMP_SUFFIX = ".spinlin-tmp"


def _fsync_dir(path: Path) -> None:
    """``fsync`` a directory (POSIX; silently skipped where the OS refuses)."""
    if os.name != "posix":  # pragma: no cover
        return
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - some file systems refuse
        pass
    finally:
        os.close(fd)


class AtomicFiles:
    """Stage several output files and publish them all at once (or none).

    Use as a context manager: :meth:`open` returns a handle on a temporary file next to each
    destination; leaving the ``with`` block normally calls :meth:`commit` (fsync, then
    ``os.replace`` of every staged file), leaving it with an exception calls :meth:`discard`
    (temporary files and the directories this object created are removed; destinations untouched).

    Parameters
    ----------
    sync_dir : bool
        Also ``fsync`` each destination directory after the renames (durability across a power
        cut; default False).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with AtomicFiles() as out:
    ...     out.open(d / "a.txt", "w").write("one")
    ...     out.open(d / "b.bin").write(b"two")
    3
    3
    >>> sorted(p.name for p in d.iterdir())
    ['a.txt', 'b.bin']
    """

    def __init__(self, *, sync_dir: bool = False):
        self.sync_dir = sync_dir
        self._staged: list[tuple[IO, Path, Path]] = []  # (handle, temporary path, destination)
        self._made_dirs: list[Path] = []
        self._done = False

    def _makedirs(self, d: Path) -> None:
        """Create ``d`` and missing parents, remembering which ones this object made."""
        missing = []
        p = d
        while not p.exists():
            missing.append(p)
            if p.parent == p:  # pragma: no cover - a missing root
                break
            p = p.parent
        for m in reversed(missing):
            m.mkdir()  # FileExistsError / NotADirectoryError / PermissionError: an OSError for the caller
            self._made_dirs.append(m)

    def open(self, path: str | os.PathLike, mode: str = "wb", *, encoding: str | None = None) -> IO:
        """A writable handle whose content becomes ``path`` at :meth:`commit`.

        Parameters
        ----------
        path : path-like
            Destination (parent directories are created; removed again on :meth:`discard`).
        mode : {'wb', 'w'}
            Binary or text (text: ``encoding`` default UTF-8, ``\\n`` line ends).
        encoding : str, optional
            Text encoding.

        Returns
        -------
        file object
            Write to it; do not close it (:meth:`commit` does).

        Raises
        ------
        ValueError
            Another mode, the same destination staged twice, or the group already finished.
        OSError
            The directory cannot be created or written.
        """
        if self._done:
            raise ValueError("AtomicFiles: already committed or discarded")
        if mode not in ("wb", "w"):
            raise ValueError(f"AtomicFiles.open: mode {mode!r} must be 'wb' or 'w'")
        dest = Path(os.path.abspath(path))
        if any(d == dest for _, _, d in self._staged):
            raise ValueError(f"AtomicFiles.open: {dest} is staged twice")
        if dest.is_dir():
            raise IsADirectoryError(f"{dest} is a directory")
        self._makedirs(dest.parent)
        flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
        while True:
            tmp = dest.with_name(f".{dest.name}.{secrets.token_hex(4)}{TMP_SUFFIX}")
            try:
                fd = os.open(tmp, flags, 0o666)  # the umask applies, as for an ordinary new file
                break
            except FileExistsError:  # pragma: no cover - 1 in 4e9
                continue
        try:
            with contextlib.suppress(OSError):
                os.chmod(fd, stat.S_IMODE(os.stat(dest).st_mode))  # a replaced file keeps its mode
            fh = (os.fdopen(fd, "wb") if mode == "wb" else
                  os.fdopen(fd, "w", encoding=encoding or "utf-8", newline="\n"))
        except BaseException:
            os.close(fd)
            os.unlink(tmp)
            raise
        self._staged.append((fh, tmp, dest))
        return fh

    @property
    def paths(self) -> list[Path]:
        """Destinations staged so far (absolute)."""
        return [d for _, _, d in self._staged]

    def commit(self) -> list[Path]:
        """Flush and fsync every staged file, then rename each over its destination.

        Returns
        -------
        list of Path
            The destinations, in staging order.

        Raises
        ------
        OSError
            A write, flush or fsync failed: everything is discarded, no destination changed.
        """
        if self._done:
            raise ValueError("AtomicFiles: already committed or discarded")
        try:
            for fh, _, _ in self._staged:
                fh.flush()
                os.fsync(fh.fileno())
                fh.close()
        except BaseException:
            self.discard()
            raise
        try:
            for _, tmp, dest in self._staged:
                os.replace(tmp, dest)
        except BaseException:  # pragma: no cover - a rename within one directory failing
            self.discard()
            raise
        self._done = True
        if self.sync_dir:
            for d in dict.fromkeys(dest.parent for _, _, dest in self._staged):
                _fsync_dir(d)
        return self.paths

    def discard(self) -> None:
        """Remove the temporary files and the directories this object created (if still empty)."""
        for fh, tmp, _ in self._staged:
            with contextlib.suppress(OSError, ValueError):
                fh.close()
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        for d in reversed(self._made_dirs):
            with contextlib.suppress(OSError):
                d.rmdir()
        self._done = True

    def __enter__(self) -> AtomicFiles:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None and not self._done:
            self.commit()
        elif not self._done:
            self.discard()


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb", *, encoding: str | None = None,
                sync_dir: bool = False) -> Iterator[IO]:
    """Context manager: a handle on a temporary file that replaces ``path`` when the block succeeds.

    Parameters
    ----------
    path : path-like
        Destination (parent directories created).
    mode : {'wb', 'w'}
        Binary or text (UTF-8 unless ``encoding``).
    encoding : str, optional
    sync_dir : bool
        Also fsync the directory after the rename.

    Yields
    ------
    file object
        E.g. ``np.savez(fh, ...)`` or ``fig.savefig(fh, format="png")``: the destination gets
        exactly ``path`` (no suffix added), and keeps its old content if the block raises.
    """
    with AtomicFiles(sync_dir=sync_dir) as group:
        yield group.open(path, mode, encoding=encoding)


def atomic_write_bytes(path: str | os.PathLike, data: bytes, *, sync_dir: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically (see the module); returns the absolute path."""
    with atomic_open(path, "wb", sync_dir=sync_dir) as fh:
        fh.write(data)
    return Path(os.path.abspath(path))


def atomic_write_text(path: str | os.PathLike, text: str, *, encoding: str = "utf-8",
                      sync_dir: bool = False) -> Path:
    """Write ``text`` to ``path`` atomically (``\\n`` line ends); returns the absolute path."""
    with atomic_open(path, "w", encoding=encoding, sync_dir=sync_dir) as fh:
        fh.write(text)
    return Path(os.path.abspath(path))
