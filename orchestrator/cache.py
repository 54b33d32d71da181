"""A per-user cache of what a run learns about an FMU from its bytes alone.

A run checks every FMU's members and parses its schema-validated model description
(:func:`orchestrator.ssp.archive.read_fmu_description`), about 60 ms an FMU; the
answer depends only on the FMU's bytes, this platform (the binaries checked) and the
fmpy that parsed it. This cache keeps the parsed description on disk, content-addressed
by the SHA-256 of the FMU, so the next process that meets the same bytes loads it in
about 5 ms.

* **Where**: ``$ORCHESTRATE_CACHE_DIR``, else ``$XDG_CACHE_HOME/orchestrate``, else
  ``~/.cache/orchestrate``; ``ORCHESTRATE_CACHE_DIR=off`` switches it off. The folder is
  made private (mode 0700); a folder that is not the user's own or that others may write
  to is not used (an entry is a pickle, trusted as the user's own files are).
* **Safe under concurrent runs**: an entry is written to a temporary file beside it and
  renamed into place, so a reader sees a whole entry or none; two writers of one key
  write the same bytes.
* **Never in the way**: an entry that cannot be read (truncated, another version,
  another key) is ignored and written anew; a write that fails (a full disk, a read-only
  folder) is skipped and the run goes on from what it computed.
* **Bounded**: after a write, the oldest entries (by last use) are removed while the
  cache holds more than :data:`MAX_BYTES`.
* ``orchestrate cache`` shows the folder and its size; ``orchestrate cache --clear``
  empties it.

Only the standard library is imported here.
"""

from __future__ import annotations

import os
import pickle
import re
import stat
import sys
import tempfile
from pathlib import Path
from typing import Any

#: Environment variable naming the cache folder, or ``off``.
CACHE_ENV = "ORCHESTRATE_CACHE_DIR"
#: Largest size [B] the cache keeps (64 MiB: some thousand FMU descriptions).
MAX_BYTES = 64 << 20
#: Format of an entry's payload: (FORMAT, key, value).
FORMAT = "orchestrate-cache-1"
SUFFIX = ".pickle"
_KEY = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]*")


def cache_folder() -> Path | None:
    """The cache folder this process uses (None: switched off)."""
    chosen = os.environ.get(CACHE_ENV, "").strip()
    if chosen.lower() == "off":
        return None
    if chosen:
        return Path(chosen).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME", "").strip()
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "orchestrate"


def _usable(folder: Path) -> Path | None:
    """``folder``, made if missing, when it is the user's own and private enough."""
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        info = folder.stat()
    except OSError:
        return None
    if not stat.S_ISDIR(info.st_mode) or info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return None
    if hasattr(os, "getuid") and info.st_uid != os.getuid():
        return None
    return folder


def _entry(kind: str, key: str) -> Path | None:
    folder = cache_folder()
    if folder is None or not _KEY.fullmatch(key) or not _KEY.fullmatch(kind):
        return None
    usable = _usable(folder / kind)
    return None if usable is None else usable / f"{key}{SUFFIX}"


def load(kind: str, key: str) -> Any | None:
    """The value stored under ``kind``/``key``, or None (absent, unreadable, foreign)."""
    path = _entry(kind, key)
    if path is None:
        return None
    try:
        with open(path, "rb") as stream:
            payload = pickle.load(stream)
        os.utime(path)  # last use, for the bound
    except FileNotFoundError:
        return None
    except Exception:  # noqa: BLE001 - a broken entry is a miss, rewritten later
        return None
    if not (isinstance(payload, tuple) and len(payload) == 3 and payload[0] == FORMAT
            and payload[1] == key):
        return None
    return payload[2]


def store(kind: str, key: str, value: Any) -> bool:
    """Keep ``value`` under ``kind``/``key``; False when it could not be written."""
    path = _entry(kind, key)
    if path is None:
        return False
    temporary = None
    try:
        data = pickle.dumps((FORMAT, key, value), protocol=pickle.HIGHEST_PROTOCOL)
        handle, name = _temporary_file(path.parent)
        temporary = Path(name)
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
        os.replace(temporary, path)
        temporary = None
    except Exception:  # noqa: BLE001 - full disk, read-only folder, unpicklable: skip
        return False
    finally:
        if temporary is not None:
            temporary.unlink(missing_ok=True)
    prune(path.parent.parent)
    return True


def _temporary_file(folder: Path) -> tuple[int, str]:
    """A new file in ``folder`` for an entry being written (descriptor, path)."""
    return tempfile.mkstemp(prefix=".incoming-", dir=folder)


def _entries(folder: Path) -> list[tuple[float, int, Path]]:
    """(last use, size, path) of every entry under ``folder``, oldest first."""
    found = []
    for path in folder.glob(f"*/*{SUFFIX}"):
        try:
            info = path.stat()
        except OSError:
            continue
        found.append((info.st_mtime, info.st_size, path))
    return sorted(found)


def prune(folder: Path, limit: int | None = None) -> int:
    """Remove the oldest entries while ``folder`` holds more than ``limit`` bytes
    (default :data:`MAX_BYTES`); returns how many were removed."""
    limit = MAX_BYTES if limit is None else limit
    entries = _entries(folder)
    total = sum(size for _, size, _ in entries)
    removed = 0
    for _, size, path in entries:
        if total <= limit:
            break
        path.unlink(missing_ok=True)
        total -= size
        removed += 1
    return removed


def usage() -> tuple[Path | None, int, int]:
    """(folder, entries, bytes) of the cache (None, 0, 0 when switched off)."""
    folder = cache_folder()
    if folder is None or not folder.is_dir():
        return folder, 0, 0
    entries = _entries(folder)
    return folder, len(entries), sum(size for _, size, _ in entries)


def clear() -> tuple[int, int]:
    """Remove every entry (and stray temporary file); (entries, bytes) removed."""
    folder = cache_folder()
    if folder is None or not folder.is_dir():
        return 0, 0
    entries = _entries(folder)
    for _, _, path in entries:
        path.unlink(missing_ok=True)
    for stray in folder.glob("*/.incoming-*"):
        stray.unlink(missing_ok=True)
    return len(entries), sum(size for _, size, _ in entries)


def platform_tag() -> str:
    """What an FMU's cached facts depend on beyond its bytes: the interpreter's
    platform and version (the binaries checked, the pickle's classes)."""
    return f"{sys.platform}-py{sys.version_info[0]}{sys.version_info[1]}"
