"""Process exit with FMUs exported by PythonFMU: release its library state first.

PythonFMU 0.7.0's export library (``binaries/linux64/<model>.so`` of every FMU it
builds) keeps a global ``std::shared_ptr`` to a small state object (128 bytes) and
also clears that pointer in a library destructor (``__attribute__((destructor))``,
the exported C function ``finalizePythonInterpreter``). When the library is still
loaded at process exit, glibc runs the C++ static destructor first (an ``exit``
handler) and the library destructor later (``_dl_fini``); the second one releases the
already freed block again: it decrements the 32-bit word at offset 8 of a freed heap
chunk. When glibc has put that chunk on its unsorted list (its per-thread cache for
that size being full), the word is the low half of the list's ``bk`` pointer, and the
next unlink of the chunk aborts the process: ``corrupted double-linked list``, rc 134,
after the run has finished and written its results (``docs/testing.md``, "an abort at
exit"). Only the first PythonFMU library a process loads stays loaded until exit (its
``STB_GNU_UNIQUE`` symbols make it undeletable); later ones are unloaded by the
importer's ``dlclose``, where the two destructors run in the safe order.

:func:`release_pythonfmu_states` calls ``finalizePythonInterpreter`` of every loaded
library that exports it, before the interpreter exits: the state is released once,
properly, and both destructors then find an empty pointer. In a process that runs
Python already (every ``orchestrate`` process), the state object holds no Python
object and its thread has long ended, so releasing it early is harmless even with an
instance still alive; a later ``fmi2Instantiate`` creates a new one, so the call
belongs at exit (:func:`install`). Linux only (the defect is in the library's Linux
branch); elsewhere, and when nothing is found, it does nothing.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import sys

#: The exported function of a PythonFMU export library that releases its state.
RELEASE = "finalizePythonInterpreter"
#: A second export required before :data:`RELEASE` is called: an FMI 2.0 binary.
FMI_EXPORT = "fmi2Instantiate"
_DELETED = " (deleted)"  # /proc/self/maps' suffix for a file removed since it was mapped

_installed = False


def mapped_libraries(maps: str = "/proc/self/maps") -> list[str]:
    """Paths of the shared objects mapped into this process, in mapping order.

    A library whose file was removed since (an FMU's temporary folder) keeps its path;
    the dynamic loader still knows it under that name.
    """
    paths: dict[str, None] = {}
    with open(maps, encoding="utf-8", errors="surrogateescape") as lines:
        for line in lines:
            fields = line.split(None, 5)
            if len(fields) < 6:
                continue
            path = fields[5].rstrip("\n")
            path = path.removesuffix(_DELETED)
            if path.startswith("/") and ".so" in os.path.basename(path):
                paths.setdefault(path, None)
    return list(paths)


def release_pythonfmu_states() -> int:
    """Call :data:`RELEASE` of every loaded PythonFMU export library; never raises.

    Returns
    -------
    int
        The number of libraries whose state was released (0 off Linux, and when no
        PythonFMU binary is loaded).
    """
    if not sys.platform.startswith("linux"):
        return 0
    import ctypes  # here: a command that loads no FMU does not pay for it

    try:
        paths = mapped_libraries()
    except OSError:
        return 0
    released = 0
    for path in paths:
        try:
            # RTLD_NOLOAD: only a library that is loaded already, found by its name.
            library = ctypes.CDLL(path, mode=os.RTLD_NOLOAD)
        except OSError:
            continue
        try:
            if hasattr(library, FMI_EXPORT) and hasattr(library, RELEASE):
                release = getattr(library, RELEASE)
                release.restype = None
                release.argtypes = ()
                release()
                released += 1
        finally:
            # Give back the reference this dlopen took (the importer still holds its own).
            with contextlib.suppress(Exception):
                import _ctypes

                _ctypes.dlclose(library._handle)
    return released


def install() -> None:
    """Run :func:`release_pythonfmu_states` at interpreter exit (once per process).

    Python's ``atexit`` handlers run before the C exit handlers and library
    destructors, and on every way the interpreter ends normally; ``os._exit`` skips
    both, which is safe too.
    """
    global _installed
    if not _installed:
        atexit.register(release_pythonfmu_states)
        _installed = True
