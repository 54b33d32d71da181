"""Result files written safely: one writer per output, never a mix of two runs,
never an input overwritten, a full disk reported with the file named.

* :class:`OutputLock` — an exclusive ``fcntl.flock`` on ``.NAME.lock`` beside an
  output, taken without waiting: a second run on the same output is refused (exit 2)
  instead of interleaving its rows with the first one's.
* :class:`RowFile` — rows go to ``NAME.XXXX.part`` in the output's folder, each one
  written whole and flushed; :meth:`RowFile.publish` renames it to ``NAME`` (atomic on
  POSIX), so a reader sees the previous file or the new complete one. A failed or
  interrupted run publishes too: the rows computed are kept under the output name.
  When a write fails (disk full, file size limit) the file is cut back to the last
  complete row and :class:`OutputError` names the file.
* :func:`check_outputs` — an output that is one of the run's inputs (the archive, the
  SSD, an SSV, a ``--parameter-set`` file) or another output is refused before the
  run starts.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import stat
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

from .errors import OutputError, UsageError

_UMASK = os.umask(0)
os.umask(_UMASK)  # read once: the published file gets the usual permissions


def describe_os_error(err: OSError, path: Path | str | None = None) -> str:
    """One sentence for an OS error on ``path`` (default: the error's own file name)."""
    where = path if path is not None else (err.filename or "file")
    reasons = {
        errno.ENOSPC: "the disk is full (no space left on device)",
        errno.EDQUOT: "the disk quota is exhausted",
        errno.EFBIG: "the file is larger than this system allows (file size limit)",
        errno.EACCES: "permission denied",
        errno.EROFS: "the file system is read-only",
        errno.EISDIR: "it is a folder",
        errno.ENOENT: "no such file or folder",
    }
    reason = reasons.get(err.errno or -1, err.strerror or str(err))
    return f"{where}: {reason}"


def is_stream(path: Path) -> bool:
    """True when ``path`` exists and is not a regular file (``/dev/stdout``, a FIFO):
    such an output is written in place, without a temporary file or a lock."""
    try:
        return not stat.S_ISREG(os.stat(path).st_mode) and not os.path.isdir(path)
    except OSError:
        return False


class RowFile:
    """An output written through a temporary file beside it (see the module docstring).

    Parameters
    ----------
    path : Path
        The final name; its folder is created if missing.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.streamed = is_stream(self.path)
        try:
            if self.streamed:  # /dev/stdout, a FIFO: written in place, never replaced
                fd, name = os.open(self.path, os.O_WRONLY), str(self.path)
            else:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                fd, name = tempfile.mkstemp(prefix=f"{self.path.name}.", suffix=".part",
                                            dir=self.path.parent)
                os.fchmod(fd, 0o666 & ~_UMASK)
        except OSError as err:
            raise OutputError(f"{describe_os_error(err, self.path)}; cannot create it"
                              ) from err
        self.partial = Path(name)
        self._fd: int | None = fd
        self.size = 0  # bytes of complete rows [B]
        self.rows = 0  # complete writes (lines, for a CSV with one row per write)

    def write(self, data: bytes) -> None:
        """Append ``data`` (one or more whole rows) or nothing: on an OS error the file
        is cut back to its last complete row and :class:`OutputError` is raised."""
        assert self._fd is not None, "write after publish"
        view = memoryview(data)
        try:
            while view:
                written = os.write(self._fd, view)
                view = view[written:]
        except OSError as err:
            with contextlib.suppress(OSError):
                os.ftruncate(self._fd, self.size)  # shrinking needs no space
            kept = f"{self.rows} complete line{'s' if self.rows != 1 else ''} kept"
            raise OutputError(f"{describe_os_error(err, self.path)}; writing stopped, the "
                              f"{kept}") from err
        self.size += len(data)
        self.rows += 1

    def discard(self) -> None:
        """Close and remove the temporary file (idempotent); the final name is untouched."""
        if self._fd is not None:
            fd, self._fd = self._fd, None
            os.close(fd)
        if not self.streamed:
            self.partial.unlink(missing_ok=True)

    def publish(self) -> Path:
        """Close and rename to the final name (idempotent); returns the final path."""
        if self._fd is None:
            return self.path
        fd, self._fd = self._fd, None
        os.close(fd)
        if self.streamed:
            return self.path
        try:
            os.replace(self.partial, self.path)
        except OSError as err:
            raise OutputError(f"{describe_os_error(err, self.path)}; the rows are in "
                              f"{self.partial}") from err
        return self.path


def write_atomically(path: Path, data: bytes) -> Path:
    """Write ``data`` to a temporary file beside ``path`` and rename it into place (a
    reader sees the old file or the new one); an OS error is an :class:`OutputError`
    naming ``path``, and leaves the old file and no temporary one."""
    rows = RowFile(path)
    try:
        rows.write(data)
        return rows.publish()
    except OutputError as err:
        rows.discard()
        cause = err.__cause__ if isinstance(err.__cause__, OSError) else OSError(str(err))
        raise OutputError(f"{describe_os_error(cause, path)}; the file was not changed"
                          ) from None
    except BaseException:
        rows.discard()
        raise


class OutputLock:
    """Exclusive lock of one output path (``.NAME.lock`` beside it).

    Not waiting (the default), a held lock is a UsageError; with ``wait`` the caller
    blocks until the owner releases it. The lock file holds the owner's process id
    (for the refusal message) and is removed on release; a lock taken on a file that
    its owner removed meanwhile is retried on the new file, so removal is safe.
    """

    def __init__(self, path: Path, wait: bool = False) -> None:
        self.path = Path(path)
        self.lock_path = self.path.with_name(f".{self.path.name}.lock")
        self.wait = wait
        self._fd: int | None = None

    def acquire(self) -> None:
        if is_stream(self.path):
            return  # a terminal or a pipe: nothing to mix up on disk
        self.lock_path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | (0 if self.wait else fcntl.LOCK_NB))
            except BlockingIOError:
                owner = os.read(fd, 32).decode("ascii", "replace").strip()
                os.close(fd)
                who = f" (process {owner})" if owner else ""
                raise UsageError(f"{self.path}: another run is writing this output{who}; "
                                 "wait for it or choose another -o") from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.lock_path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)  # the previous owner removed the file we locked: lock the new one
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd

    def release(self) -> None:
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        with contextlib.suppress(OSError):
            os.unlink(self.lock_path)  # still locked: no one else can hold this file
        os.close(fd)

    def __enter__(self) -> OutputLock:
        self.acquire()
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.abspath(a) == os.path.abspath(b)


def input_files(path: Path, parameter_sets: Iterable[Path] = ()) -> list[Path]:
    """The files a run reads: the archive (or the SSD, with the files it references,
    for a folder or an ``.ssd``) and the ``--parameter-set`` files."""
    from .ssp.archive import referenced_sources

    path = Path(path)
    found: list[Path] = []
    ssd = path / "SystemStructure.ssd" if path.is_dir() else path
    found.append(ssd)
    if ssd.suffix.lower() == ".ssd" and ssd.is_file():
        found += [ssd.parent / name for name in referenced_sources(ssd)]
    found += [Path(p) for p in parameter_sets]
    return found


def check_outputs(outputs: Sequence[tuple[str, Path]], inputs: Iterable[Path]) -> None:
    """Refuse (UsageError, exit 2) an output that is a folder, an input or another output.

    Parameters
    ----------
    outputs : sequence of (label, path)
        E.g. ``("-o", results.csv)``, ``("run record", results.run.json)``.
    inputs : iterable of Path
        From :func:`input_files`.
    """
    inputs = list(inputs)
    for index, (label, output) in enumerate(outputs):
        if Path(output).is_dir():
            raise UsageError(f"{label} {output}: is a folder; give a file name")
        name = Path(output).name
        if label != "run record" and name.lower().endswith(".run.json"):
            # another run's record has that name: `-o x.csv` writes x.run.json
            stem = name[:-len(".run.json")] or "results"
            raise UsageError(f"{label} {output}: is the name of a run record (*.run.json), "
                             f"which another run would overwrite or has written; give "
                             f"another name, e.g. {stem}.csv")
        for source in inputs:
            if _same_file(output, source):
                raise UsageError(f"{label} {output}: is an input of the run ({source}); "
                                 "refusing to overwrite it")
        for other_label, other in outputs[:index]:
            if _same_file(output, other):
                raise UsageError(f"{label} {output}: is also the {other_label}; choose "
                                 "different names")


@contextlib.contextmanager
def claimed(paths: Iterable[Path]) -> Iterator[None]:
    """Hold an :class:`OutputLock` on every path for the context's duration."""
    with contextlib.ExitStack() as stack:
        for path in paths:
            stack.enter_context(OutputLock(path))
        yield
