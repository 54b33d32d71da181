"""Builds are safe to run at the same time: every writer has its own temporary file,
renamed into place atomically, and the automatic rebuild of the archive is decided
under a lock (one process builds, the others wait and find it current)."""

from __future__ import annotations

import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from orchestrator.result_files import OutputLock

REPO = Path(__file__).resolve().parents[2]
START_TIMEOUT = 120.0  # [s] for processes to get ready on a loaded 2-core machine

# Each writer waits for the 'go' file, so that all of them write at the same moment.
_WRITER = """
import os, sys, time
from pathlib import Path
sys.path.insert(0, {repo!r})
from fmus.build import write_zip
go, target, tag = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
Path(sys.argv[4]).touch()
while not go.exists():
    time.sleep(0.005)
for round in range(20):
    write_zip(target, [("a.txt", tag.encode() * 200_000), ("b.txt", tag.encode())])
"""


def _start_together(script: str, argv: list[list[str]], tmp_path: Path
                    ) -> list[subprocess.Popen]:
    """Start one process per argument list, release them at once, return them."""
    go = tmp_path / "go"
    procs, ready = [], []
    for index, args in enumerate(argv):
        flag = tmp_path / f"ready{index}"
        ready.append(flag)
        procs.append(subprocess.Popen([sys.executable, "-c", script, str(go), *args,
                                       str(flag)], cwd=REPO, stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True))
    deadline = time.monotonic() + START_TIMEOUT
    while not all(flag.exists() for flag in ready):
        assert time.monotonic() < deadline, "writers did not start"
        assert all(p.poll() is None for p in procs), [p.communicate() for p in procs]
        time.sleep(0.01)
    go.touch()
    return procs


def test_concurrent_writes_of_one_zip_all_succeed_and_leave_a_whole_archive(
        tmp_path: Path) -> None:
    target = tmp_path / "out" / "same.fmu"
    procs = _start_together(_WRITER.format(repo=str(REPO)),
                            [[str(target), tag] for tag in "ABCD"], tmp_path)
    for proc in procs:
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
    with zipfile.ZipFile(target) as packed:
        assert packed.testzip() is None
        tag = packed.read("b.txt").decode()
        assert tag in "ABCD"
        assert packed.read("a.txt") == tag.encode() * 200_000  # one writer's, not a mix
    assert sorted(p.name for p in target.parent.iterdir()) == ["same.fmu"]  # no leftovers


def test_a_failed_write_leaves_no_temporary_file_and_the_old_archive(tmp_path: Path) -> None:
    from fmus.build import write_zip

    target = write_zip(tmp_path / "x.fmu", [("a.txt", b"old")])
    with pytest.raises(TypeError):
        write_zip(target, [("a.txt", "not bytes"), ("b.txt", 3)])  # type: ignore[list-item]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.fmu"]
    assert zipfile.ZipFile(target).read("a.txt") == b"old"


_LOCKER = """
import sys, time
from pathlib import Path
sys.path.insert(0, {repo!r})
from orchestrator.result_files import OutputLock
go, target, log = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])
Path(sys.argv[4]).touch()
while not go.exists():
    time.sleep(0.005)
with OutputLock(target, wait=True):
    with log.open("a") as out:
        out.write("enter\\n")
    time.sleep(0.2)
    with log.open("a") as out:
        out.write("leave\\n")
"""


def test_waiting_locks_serialize_processes(tmp_path: Path) -> None:
    log = tmp_path / "log.txt"
    procs = _start_together(_LOCKER.format(repo=str(REPO)),
                            [[str(tmp_path / "arm2.ssp"), str(log)] for _ in range(4)],
                            tmp_path)
    for proc in procs:
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
    assert log.read_text().split() == ["enter", "leave"] * 4  # never two inside at once
    assert not (tmp_path / ".arm2.ssp.lock").exists()


def test_a_held_output_lock_is_refused_without_waiting(tmp_path: Path) -> None:
    from orchestrator.errors import UsageError

    with OutputLock(tmp_path / "r.csv"):
        with pytest.raises(UsageError, match=r"r\.csv: another run is writing this output "
                                             rf"\(process {__import__('os').getpid()}\)"):
            OutputLock(tmp_path / "r.csv").acquire()
    with OutputLock(tmp_path / "r.csv"):  # released: free again
        pass


_REBUILDER = """
import sys, time
from pathlib import Path
sys.path.insert(0, {repo!r})
import dataclasses
import orchestrator.artifacts as artifacts
from arm2.build import PRODUCT
go, archive = Path(sys.argv[1]), Path(sys.argv[2])
product = dataclasses.replace(PRODUCT, archive=archive)
Path(sys.argv[3]).touch()
while not go.exists():
    time.sleep(0.005)
print("built" if artifacts.ensure_built(archive, [product]) else "current")
"""


def test_concurrent_automatic_rebuilds_build_once_and_all_succeed(tmp_path: Path) -> None:
    # Three processes find the archive missing at the same moment (about 4 s).
    archive = tmp_path / "arm2.ssp"
    procs = _start_together(_REBUILDER.format(repo=str(REPO)),
                            [[str(archive)] for _ in range(3)], tmp_path)
    outcomes = []
    for proc in procs:
        out, err = proc.communicate(timeout=600)
        assert proc.returncode == 0, err
        outcomes.append(out.strip())
    assert sorted(outcomes) == ["built", "current", "current"]
    from arm2.build import PRODUCT
    from orchestrator.artifacts import is_current

    assert is_current(archive, PRODUCT)
    assert sorted(p.name for p in tmp_path.iterdir() if "arm2" in p.name) == ["arm2.ssp"]
