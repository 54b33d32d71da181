"""Temporary folders name their owner; those whose owner ended are reaped at the next
start (orchestrator.scratch), safely: never a folder whose owner runs, never one another
reaper holds, never through a symbolic link, never a folder without the marker or
outside the product's prefix. Then real crashes (``os._exit`` in an FMU, SIGKILL, a
killed sweep) and a sweep's dask scratch space.

The unit tests reap only a private base (``base``); the tests that run ``orchestrate``
give it a private ``TMPDIR``, so nothing of another process is counted."""

from __future__ import annotations

import fcntl
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
import zipfile
from pathlib import Path

import pytest

from orchestrator import cli, scratch
from orchestrator.ssp import archive

READY_SECONDS = 120.0  # generous: the machine may be loaded


@pytest.fixture
def base(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A private temporary base, the only one this process makes folders in and reaps;
    the reaper of this process has not run yet."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    monkeypatch.setattr(archive, "plain_temp_bases", lambda: iter([str(folder)]))
    monkeypatch.setattr(scratch, "_LAST_REAP", None)
    return folder


@pytest.fixture(scope="module")
def ended() -> scratch.Owner:
    """A process of this machine that has ended (killed and waited for)."""
    proc = subprocess.Popen(["sleep", "60"])
    found = scratch.process_stat(proc.pid)
    assert found is not None
    proc.kill()
    proc.wait()
    return scratch.this_process()._replace(pid=proc.pid, start=found[1])


def left(base: Path, name: str, owner: scratch.Owner | None) -> Path:
    """A folder ``base/name`` as a run leaves it: files, a subfolder, the marker of
    ``owner`` (None: no marker)."""
    folder = base / name
    (folder / "0_Model" / "binaries").mkdir(parents=True)
    (folder / "0_Model" / "binaries" / "model.so").write_bytes(b"\x7fELF" + bytes(100))
    (folder / "SystemStructure.ssd").write_text("<ssd/>")
    if owner is not None:
        scratch.mark(folder, owner)
    return folder


def names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


# -- the marker --------------------------------------------------------------------------

def test_a_new_temporary_folder_names_this_process(base: Path) -> None:
    folder = archive.private_tempdir("orchestrate_t_")
    text = (folder / scratch.MARKER).read_text()
    me = scratch.this_process()
    assert text.endswith("\n") and text.count("\n") == 1
    assert list(json.loads(text)) == ["boot", "host", "pid", "pidns", "schema", "start"]
    assert json.loads(text) == {"schema": 1, "pid": os.getpid(), "start": me.start,
                                "boot": me.boot, "host": os.uname().nodename,
                                "pidns": me.pidns}
    assert scratch.read_owner(folder) == me
    assert me.start == scratch.process_stat(os.getpid())[1]  # type: ignore[index]
    assert me.boot == Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    assert me.pidns == os.readlink("/proc/self/ns/pid")
    assert (folder / scratch.MARKER).stat().st_mode & 0o777 == 0o600
    with scratch.temporary_folder("orchestrate_t_") as other:
        assert scratch.read_owner(other) == me and other.parent == base
    assert not other.exists()


def test_the_fallback_temporary_folder_is_marked_too(base: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """No plain base: the usual temporary folder, marked all the same."""
    monkeypatch.setattr(archive, "is_plain_path", lambda path: False)
    monkeypatch.setattr(archive, "plain_temp_bases", lambda: iter([]))
    folder = archive.private_tempdir("orchestrate_t_")
    assert folder.parent == base and scratch.read_owner(folder) == scratch.this_process()


def test_this_process_is_computed_again_after_a_fork(monkeypatch: pytest.MonkeyPatch) -> None:
    me = scratch.this_process()
    assert scratch.this_process() is me  # cached
    monkeypatch.setattr(scratch, "_SELF", me._replace(pid=me.pid + 1))
    assert scratch.this_process() == me


@pytest.mark.parametrize("text", [
    "", "not json", "[1]", '{"schema": 2, "pid": 5, "start": 1, "boot": null, "host": "h", '
    '"pidns": null}', '{"pid": 5, "start": 1, "boot": null, "host": "h", "pidns": null}',
    '{"schema": 1, "pid": "5", "start": 1, "boot": null, "host": "h", "pidns": null}',
    '{"schema": 1, "pid": 0, "start": 1, "boot": null, "host": "h", "pidns": null}',
    '{"schema": 1, "pid": true, "start": 1, "boot": null, "host": "h", "pidns": null}',
    '{"schema": 1, "pid": 5, "start": 1.5, "boot": null, "host": "h", "pidns": null}',
    '{"schema": 1, "pid": 5, "start": 1, "boot": 3, "host": "h", "pidns": null}',
    '{"schema": 1, "pid": 5, "start": 1, "boot": null, "host": null, "pidns": null}',
    '{"schema": 1, "pid": 5, "start": 1, "boot": null, "host": "h", "pidns": 7}',
    b"\xff\xfe",
])
def test_a_marker_that_is_not_one_names_no_owner(text: str | bytes) -> None:
    assert scratch.Owner.from_json(text) is None


def test_a_marker_round_trips_with_unknown_fields() -> None:
    owner = scratch.Owner(5, None, None, "h", None)
    assert scratch.Owner.from_json(owner.to_json()) == owner
    assert scratch.Owner.from_json(owner.to_json().encode()) == owner
    init = scratch.Owner(1, 0, "b", "h", "pid:[1]")  # the smallest pid and start time
    assert scratch.Owner.from_json(init.to_json()) == init


def test_without_a_readable_stat_this_process_has_no_start_time(
        monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(pid: int) -> None:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(scratch, "process_stat", refuse)
    monkeypatch.setattr(scratch, "_SELF", None)
    me = scratch.this_process()
    assert me.pid == os.getpid() and me.start is None and me.host == os.uname().nodename


def test_a_marker_is_never_overwritten_and_a_failed_one_fails_nothing(tmp_path: Path,
                                                                       ended) -> None:
    scratch.mark(tmp_path, ended)
    scratch.mark(tmp_path)  # exists already: kept as it is
    assert scratch.read_owner(tmp_path) == ended
    scratch.mark(tmp_path / "missing")  # no folder: nothing written, nothing raised
    assert scratch.read_owner(tmp_path / "missing") is None
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / scratch.MARKER).mkdir()  # not a file
    assert scratch.read_owner(tmp_path / "sub") is None


def test_process_stat_reads_a_command_name_with_spaces_and_parentheses(tmp_path: Path
                                                                       ) -> None:
    program = tmp_path / "a b) (c"
    program.symlink_to("/bin/sleep")
    proc = subprocess.Popen([str(program), "60"])
    try:
        deadline = time.monotonic() + READY_SECONDS
        while b"a b) (c" not in Path(f"/proc/{proc.pid}/stat").read_bytes():
            assert time.monotonic() < deadline
            time.sleep(0.01)
        state, start = scratch.process_stat(proc.pid)  # type: ignore[misc]
        fields = Path(f"/proc/{proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        assert state in (b"S", b"R") and start == int(fields[19])
    finally:
        proc.kill()
        proc.wait()
    assert scratch.process_stat(proc.pid) is None or scratch.process_stat(proc.pid)[1] != start


# -- whose folder is reaped --------------------------------------------------------------

def test_a_folder_whose_owner_ended_is_reaped_at_the_next_start(base: Path, ended) -> None:
    """The next command (here `orchestrate compare`, which makes no temporary folder)
    removes it, subfolders included; a live folder beside it stays."""
    dead = left(base, "orchestrate_fmu_abc12345", ended)
    live = left(base, "orchestrate_live1234", scratch.this_process())
    assert cli.main(["compare", str(base / "none.csv"), str(base / "none.csv")]) == 2
    assert not dead.exists() and live.exists()
    assert names(base) == ["orchestrate_live1234"]


def test_the_first_temporary_folder_of_a_process_reaps_and_then_waits(
        base: Path, ended, monkeypatch: pytest.MonkeyPatch) -> None:
    """An API run's first temporary folder reaps; the next ones within REAP_INTERVAL do
    not scan again; after it, or in another process (a fork), they do."""
    left(base, "orchestrate_1", ended)
    made = archive.private_tempdir("orchestrate_run_")
    assert names(base) == [made.name]
    left(base, "orchestrate_2", ended)
    assert scratch.reap_at_start() == []
    assert archive.private_tempdir("orchestrate_run_").exists()
    assert (base / "orchestrate_2").exists()
    pid, at = scratch._LAST_REAP  # type: ignore[misc]
    monkeypatch.setattr(scratch, "_LAST_REAP", (pid + 1, at))  # as in a forked child
    assert scratch.reap_at_start() == [base / "orchestrate_2"]
    left(base, "orchestrate_3", ended)
    monkeypatch.setattr(scratch, "_LAST_REAP", (pid, at - scratch.REAP_INTERVAL - 1))
    assert scratch.reap_at_start() == [base / "orchestrate_3"]
    assert scratch._LAST_REAP[0] == pid and scratch._LAST_REAP[1] > at  # type: ignore[index]


def _owned_file(base: Path, owner: scratch.Owner, name: str = "md") -> Path:
    """A temporary file as :func:`archive.private_tempfile` names it for ``owner``."""
    path = base / f"{scratch.owned_prefix(f'orchestrate_{name}_', owner)}abc123.xml"
    path.write_text("<fmiModelDescription/>")
    return path


def test_a_temporary_file_names_its_owner_and_is_reaped_once_that_ended(base: Path,
                                                                         ended) -> None:
    """A killed process leaves its modelDescription.xml copy: the name says whose it is,
    the next start removes it; files of live owners, of other hosts or namespaces, links
    and files named otherwise stay."""
    made = archive.private_tempfile("orchestrate_md_", ".xml")
    me = scratch.this_process()
    assert made.name.startswith(f"orchestrate_md_o{me.pid}.{me.start}.")
    dead = _owned_file(base, ended)
    dead_no_start = _owned_file(base, ended._replace(start=None), "x")
    reused = _owned_file(base, me._replace(start=me.start - 1), "reused")  # type: ignore[operator]
    far = _owned_file(base, ended._replace(host=me.host + "x"), "far")
    ns = _owned_file(base, ended._replace(pidns="pid:[1]"), "ns")
    link = base / f"{scratch.owned_prefix('orchestrate_ln_', ended)}abc.xml"
    link.symlink_to(far)
    other = base / "orchestrate_md_q1.2.3_abc.xml"
    other.write_text("")
    removed = scratch.reap([str(base)])
    assert sorted(removed) == sorted([dead, dead_no_start, reused])
    assert names(base) == sorted(p.name for p in (made, far, ns, link, other))


def test_the_owner_tag_of_a_file_without_start_time(ended) -> None:
    tag = scratch.owned_prefix("orchestrate_md_", ended._replace(start=None))
    assert tag.startswith(f"orchestrate_md_o{ended.pid}.x.") and tag.endswith("_")
    assert scratch._OWNED_FILE.match(tag + "abc.xml")


def test_a_folder_whose_owner_runs_is_kept(base: Path, ended) -> None:
    proc = subprocess.Popen(["sleep", "60"])
    try:
        other = scratch.this_process()._replace(pid=proc.pid,
                                                start=scratch.process_stat(proc.pid)[1])  # type: ignore[index]
        left(base, "orchestrate_mine", scratch.this_process())
        left(base, "orchestrate_other", other)
        left(base, "orchestrate_dead", ended)
        assert scratch.reap([str(base)]) == [base / "orchestrate_dead"]
        assert names(base) == ["orchestrate_mine", "orchestrate_other"]
    finally:
        proc.kill()
        proc.wait()
    # Once it ended (a zombie until waited for, then gone) it is reaped.
    assert scratch.reap([str(base)]) == [base / "orchestrate_other"]


def test_a_zombie_owner_has_ended(base: Path) -> None:
    proc = subprocess.Popen(["sleep", "60"])
    owner = scratch.this_process()._replace(pid=proc.pid,
                                            start=scratch.process_stat(proc.pid)[1])  # type: ignore[index]
    left(base, "orchestrate_z", owner)
    os.kill(proc.pid, signal.SIGKILL)
    deadline = time.monotonic() + READY_SECONDS
    while scratch.process_stat(proc.pid)[0] != b"Z":  # type: ignore[index]
        assert time.monotonic() < deadline
        time.sleep(0.01)
    try:
        assert scratch.reap([str(base)]) == [base / "orchestrate_z"]
    finally:
        proc.wait()


def test_a_reused_pid_with_another_start_time_is_reaped(base: Path) -> None:
    me = scratch.this_process()
    left(base, "orchestrate_before", me._replace(start=me.start - 1))  # type: ignore[operator]
    left(base, "orchestrate_now", me)
    assert scratch.reap([str(base)]) == [base / "orchestrate_before"]
    assert names(base) == ["orchestrate_now"]


def test_owners_out_of_sight_are_kept_and_an_earlier_boot_has_ended(base: Path,
                                                                    ended) -> None:
    """Another host or pid namespace: its processes cannot be seen, kept. Another boot
    id: the machine restarted since (pid and start time mean nothing now), reaped."""
    me = scratch.this_process()
    left(base, "orchestrate_host", ended._replace(host=me.host + "x"))
    left(base, "orchestrate_ns", ended._replace(pidns="pid:[1]"))
    left(base, "orchestrate_boot", me._replace(boot="another-boot"))
    left(base, "orchestrate_noboot", me._replace(boot=None))
    left(base, "orchestrate_nostart", me._replace(start=None))
    assert scratch.reap([str(base)]) == [base / "orchestrate_boot"]
    assert names(base) == ["orchestrate_host", "orchestrate_noboot", "orchestrate_nostart",
                           "orchestrate_ns"]
    left(base, "orchestrate_deadnostart", ended._replace(start=None, boot=None))
    assert scratch.reap([str(base)]) == [base / "orchestrate_deadnostart"]


def test_without_proc_only_the_pid_is_asked(monkeypatch: pytest.MonkeyPatch) -> None:
    """No ``/proc``: signal 0 asks whether the pid exists (os.kill is faked here, so no
    process is ever signalled, whatever a mutant sends)."""
    me = scratch.this_process()
    real_isdir = os.path.isdir
    monkeypatch.setattr(os.path, "isdir", lambda p: p != "/proc/self" and real_isdir(p))
    asked: list[tuple[int, int]] = []

    def kill(pid: int, signum: int) -> None:
        asked.append((pid, signum))
        if pid == 999_999:
            raise ProcessLookupError(3, "No such process")
        if pid == 999_998:
            raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "kill", kill)
    assert scratch.owner_alive(me._replace(start=me.start + 1))  # type: ignore[operator]
    assert not scratch.owner_alive(me._replace(pid=999_999))
    assert scratch.owner_alive(me._replace(pid=999_998))  # another user's: it runs
    assert asked == [(me.pid, 0), (999_999, 0), (999_998, 0)]


def test_an_unreadable_process_counts_as_running(ended, monkeypatch: pytest.MonkeyPatch
                                                 ) -> None:
    def refuse(pid: int) -> None:
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(scratch, "process_stat", refuse)
    assert scratch.owner_alive(ended)


def test_folders_without_marker_or_of_another_name_are_kept(base: Path, ended,
                                                             tmp_path: Path) -> None:
    left(base, "orchestrate_nomarker", None)
    left(base, "other_dead", ended)
    left(base, "Orchestrate_dead", ended)
    left(base, "orchestrate", ended)  # the prefix is orchestrate_
    broken = left(base, "orchestrate_broken", None)
    (broken / scratch.MARKER).write_text("{not json")
    (base / "orchestrate_file").write_text(ended.to_json())  # a file, not a folder
    linked = left(base, "orchestrate_linkedmarker", None)
    elsewhere = tmp_path / "marker.json"
    elsewhere.write_text(ended.to_json())
    (linked / scratch.MARKER).symlink_to(elsewhere)  # a marker is never followed
    left(base, "orchestrate_dead", ended)
    assert scratch.reap([str(base)]) == [base / "orchestrate_dead"]
    assert names(base) == ["Orchestrate_dead", "orchestrate", "orchestrate_broken",
                           "orchestrate_file", "orchestrate_linkedmarker",
                           "orchestrate_nomarker", "other_dead"]
    assert (linked / "SystemStructure.ssd").exists() and elsewhere.exists()


def test_a_symlink_is_not_followed(base: Path, ended, tmp_path: Path) -> None:
    """A link named like a folder of the product, to a dead folder elsewhere: neither
    is touched. Links inside a reaped folder are removed, not what they point to."""
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    target = left(elsewhere, "orchestrate_target", ended)
    (base / "orchestrate_link").symlink_to(target)
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "keep.txt").write_text("keep")
    dead = left(base, "orchestrate_dead", ended)
    (dead / "to_outside").symlink_to(outside)
    (dead / "0_Model" / "to_file").symlink_to(outside / "keep.txt")
    assert scratch.reap([str(base)]) == [base / "orchestrate_dead"]
    assert names(base) == ["orchestrate_link"] and (base / "orchestrate_link").is_symlink()
    assert names(target) == [scratch.MARKER, "0_Model", "SystemStructure.ssd"]
    assert (outside / "keep.txt").read_text() == "keep"


def test_folders_of_another_user_are_kept(base: Path, ended) -> None:
    if os.getuid() != 0:
        pytest.skip("only root can give a folder to another user")
    other = left(base, "orchestrate_theirs", ended)
    os.chown(other, 4242, 4242)
    left(base, "orchestrate_dead", ended)
    assert scratch.reap([str(base)]) == [base / "orchestrate_dead"]
    assert names(base) == ["orchestrate_theirs"]


def test_reaping_is_bounded_per_call(base: Path, ended, monkeypatch: pytest.MonkeyPatch
                                     ) -> None:
    for k in range(5):
        left(base, f"orchestrate_{k}", ended)
    assert len(scratch.reap([str(base)], limit=2)) == 2
    assert len(names(base)) == 3
    monkeypatch.setattr(scratch, "REAP_LIMIT", 1)
    assert len(scratch.reap([str(base)])) == 1  # the default bound is REAP_LIMIT
    assert len(names(base)) == 2
    second = base.parent / "second"
    second.mkdir()
    for k in range(3):
        left(second, f"orchestrate_{k}", ended)
    # The bound is over all bases: 2 here, then 1 of the second base's 3.
    assert len(scratch.reap([str(base), str(second)], limit=3)) == 3
    assert names(base) == [] and len(names(second)) == 2


def test_a_base_after_the_bound_is_not_even_listed(base: Path, ended,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    left(base, "orchestrate_0", ended)
    listed: list[str] = []
    reap_base = scratch._reap_base

    def recording(where: str, limit: int) -> list[Path]:
        listed.append(where)
        return reap_base(where, limit)

    monkeypatch.setattr(scratch, "_reap_base", recording)
    assert scratch.reap([str(base), str(base.parent)], limit=1) == [base / "orchestrate_0"]
    assert listed == [str(base)]


def test_the_bases_are_those_temporary_folders_are_made_in(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    plain = tmp_path / "plain"
    plain.mkdir()
    (tmp_path / "alias").symlink_to(plain)
    monkeypatch.setattr(tempfile, "tempdir", str(plain))
    assert scratch.reap_bases() == list(dict.fromkeys(
        [str(plain), *(b for b in ("/tmp", "/var/tmp", "/dev/shm", os.getcwd())
                       if archive.is_plain_path(b) and os.access(b, os.W_OK))]))
    monkeypatch.setattr(archive, "plain_temp_bases", lambda: iter([str(tmp_path / "alias")]))
    assert scratch.reap_bases() == [str(tmp_path / "alias")]  # the same folder once


def test_reaping_never_fails_a_run(base: Path, ended, monkeypatch: pytest.MonkeyPatch
                                   ) -> None:
    left(base, "orchestrate_dead", ended)
    assert scratch.reap([str(base / "missing"), str(base / "orchestrate_dead" /
                                                   "SystemStructure.ssd")]) == []

    def broken(base: str, limit: int) -> list[Path]:
        raise RuntimeError("a bug")

    monkeypatch.setattr(scratch, "_reap_base", broken)
    assert scratch.reap([str(base)]) == []
    assert archive.private_tempdir("orchestrate_t_").is_dir()

    def interrupted(base: str, limit: int) -> list[Path]:
        from orchestrator.errors import Interrupted

        raise Interrupted(signal.SIGINT)

    monkeypatch.setattr(scratch, "_reap_base", interrupted)
    from orchestrator.errors import Interrupted

    with pytest.raises(Interrupted):  # a signal still ends the run at once
        scratch.reap([str(base)])


def test_a_folder_that_cannot_be_emptied_keeps_its_marker(base: Path, ended,
                                                          monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    """Something left inside (here: rmtree does nothing): the marker stays, so a later
    reaper recognizes the folder and tries again."""
    import shutil

    dead = left(base, "orchestrate_dead", ended)
    (dead / "file.txt").write_text("x")
    rmtree = shutil.rmtree
    monkeypatch.setattr(shutil, "rmtree", lambda *a, **k: None)
    assert scratch.reap([str(base)]) == []
    (claimed,) = base.iterdir()
    assert claimed.name.startswith(scratch.REAPING_PREFIX)
    assert names(claimed) == [scratch.MARKER, "0_Model"]
    monkeypatch.setattr(shutil, "rmtree", rmtree)
    assert scratch.reap([str(base)]) == [claimed]
    assert names(base) == []


# -- concurrency ---------------------------------------------------------------------------

def test_a_folder_another_reaper_holds_is_left_to_it(base: Path, ended) -> None:
    held = left(base, "orchestrate_held", ended)
    left(base, "orchestrate_free", ended)
    handle = os.open(held, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert scratch.reap([str(base)]) == [base / "orchestrate_free"]
        assert names(base) == ["orchestrate_held"]
    finally:
        os.close(handle)  # the other reaper ended: its lock is gone
    assert scratch.reap([str(base)]) == [held]


def test_a_claimed_folder_of_a_reaper_that_died_is_finished(base: Path, ended) -> None:
    half = left(base, scratch.REAPING_PREFIX + "half", ended)  # died while emptying
    empty = base / (scratch.REAPING_PREFIX + "empty")  # died after the marker went
    empty.mkdir()
    (base / (scratch.REAPING_PREFIX + "full")).mkdir()  # no marker, not empty: unknown
    (base / (scratch.REAPING_PREFIX + "full") / "x").write_text("x")
    left(base, scratch.REAPING_PREFIX + "live", scratch.this_process())
    assert sorted(scratch.reap([str(base)])) == [empty, half]
    assert names(base) == [scratch.REAPING_PREFIX + "full", scratch.REAPING_PREFIX + "live"]


def test_a_claimed_folder_is_the_one_that_was_checked(base: Path, ended,
                                                      monkeypatch: pytest.MonkeyPatch
                                                      ) -> None:
    """Replaced by another folder between the check and the rename (lstat of the new
    name shows another inode): nothing is removed."""
    dead = left(base, "orchestrate_dead", ended)
    real_lstat = os.lstat

    def other_inode(path: str) -> os.stat_result:
        found = real_lstat(path)
        if os.path.basename(path).startswith(scratch.REAPING_PREFIX):
            return os.stat_result((found.st_mode, found.st_ino + 1, *tuple(found)[2:]))
        return found

    monkeypatch.setattr(os, "lstat", other_inode)
    assert scratch.reap([str(base)]) == []
    (claimed,) = base.iterdir()
    assert claimed.name.startswith(scratch.REAPING_PREFIX) and not dead.exists()
    assert names(claimed) == [scratch.MARKER, "0_Model", "SystemStructure.ssd"]


def test_concurrent_reapers_in_threads_remove_each_folder_once(base: Path, ended) -> None:
    folders = {left(base, f"orchestrate_{k:02d}", ended) for k in range(40)}
    live = left(base, "orchestrate_live", scratch.this_process())
    barrier = threading.Barrier(4)
    results: list[list[Path]] = []
    errors: list[BaseException] = []

    def reaper() -> None:
        try:
            barrier.wait()
            results.append(scratch.reap([str(base)], limit=100))
        except BaseException as err:  # noqa: BLE001 - reported below
            errors.append(err)

    threads = [threading.Thread(target=reaper) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    removed = [path for result in results for path in result]
    assert len(removed) == len(folders) and set(removed) == folders  # each exactly once
    assert names(base) == [live.name]


def test_concurrent_reapers_in_processes_remove_each_folder_once(base: Path, ended) -> None:
    for k in range(60):
        left(base, f"orchestrate_{k:02d}", ended)
    go = base.parent / "go"
    code = ("import os, sys, time\n"
            "from orchestrator import scratch\n"
            "open(sys.argv[3], 'w').close()\n"  # imported: ready
            "while not os.path.exists(sys.argv[2]): time.sleep(0.001)\n"
            "print(len(scratch.reap([sys.argv[1]], limit=1000)))\n")
    ready = [base.parent / f"ready{k}" for k in range(3)]
    procs = [subprocess.Popen([sys.executable, "-c", code, str(base), str(go), str(flag)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for flag in ready]
    for proc in procs:
        _wait_for(lambda: all(flag.exists() for flag in ready), proc)
    go.touch()  # all three start reaping the same 60 folders at once
    counts = []
    for proc in procs:
        out, err = proc.communicate(timeout=READY_SECONDS)
        assert proc.returncode == 0, err
        counts.append(int(out))
    assert sum(counts) == 60 and names(base) == []


# -- real crashes --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def hazard_ssp(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The CoHazard system packed as an .ssp archive (unpacked to a temporary folder
    too, not only its FMU)."""
    from tests.support.hazard_runs import hazard_system

    folder = tmp_path_factory.mktemp("hazard")
    hazard_system(folder / "sys")
    packed = folder / "hazard.ssp"
    with zipfile.ZipFile(packed, "w") as zf:
        for path in sorted((folder / "sys").rglob("*")):
            if path.is_file():
                zf.write(path, path.relative_to(folder / "sys").as_posix())
    return packed


def _orchestrate(args: list[str], tmp: Path, **env: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "orchestrator.cli", *args],
                            env={**os.environ, "TMPDIR": str(tmp), **env},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _wait_for(condition: object, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + READY_SECONDS
    while not condition():  # type: ignore[operator]
        if proc.poll() is not None:
            raise AssertionError(f"exited {proc.returncode}: {proc.communicate()[1]}")
        assert time.monotonic() < deadline, "never ready"
        time.sleep(0.02)


def _marked(tmp: Path) -> list[Path]:
    return sorted(p for p in tmp.iterdir() if (p / scratch.MARKER).is_file())


@pytest.mark.integration
@pytest.mark.parametrize("crash", ["_exit", "SIGKILL"])
def test_a_crashed_run_leaves_folders_that_the_next_run_reaps(hazard_ssp: Path,
                                                              tmp_path: Path,
                                                              crash: str) -> None:
    """An FMU calls ``os._exit`` while stepping (no --isolate), or the process is
    killed while stepping: the unpacked archive and the extracted FMU stay, marked with
    the dead process; the next run removes them and leaves nothing itself."""
    tmp, markers = tmp_path / "tmp", tmp_path / "markers"
    tmp.mkdir()
    markers.mkdir()
    env = {"COHAZARD_DIR": str(markers), "COHAZARD_AT": "0.5"}
    if crash == "_exit":
        env["COHAZARD_CRASH"] = "exit"
    else:
        env["COHAZARD_SLEEP_STEP"] = "600"
    proc = _orchestrate([str(hazard_ssp), "-q", "-o", str(tmp_path / "a.csv")], tmp, **env)
    if crash == "SIGKILL":
        _wait_for((markers / "step").exists, proc)
        os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=READY_SECONDS)
    assert proc.returncode == (7 if crash == "_exit" else -signal.SIGKILL)
    leftovers = _marked(tmp)
    assert sorted("fmu" if p.name.startswith("orchestrate_fmu_") else "ssp"
                  for p in leftovers) == ["fmu", "ssp"]
    assert all(scratch.read_owner(p).pid == proc.pid for p in leftovers)  # type: ignore[union-attr]
    assert names(tmp) == [p.name for p in leftovers]
    again = _orchestrate([str(hazard_ssp), "-q", "-o", str(tmp_path / "b.csv")], tmp)
    _, err = again.communicate(timeout=READY_SECONDS)
    assert again.returncode == 0, err
    assert names(tmp) == []


@pytest.mark.integration
def test_a_sweep_leaves_no_dask_scratch_folder(arm2_ssp: Path, tmp_path: Path) -> None:
    """`orchestrate sweep` on its own LocalCluster: dask's scratch space (its workers'
    and nannies' folders, the lock files) was in a private temporary folder, removed
    with everything else when the sweep ended."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = _orchestrate(["sweep", str(arm2_ssp), "--grid", "planner.order=3,5",
                         "--stop-time", "0.05", "--workers", "1", "-q",
                         "-o", str(tmp_path / "study")], tmp)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert (tmp_path / "study" / "cases.parquet").is_file()
    assert names(tmp) == []


@pytest.mark.integration
def test_a_killed_sweep_is_reaped_by_the_next_start(arm2_ssp: Path, tmp_path: Path) -> None:
    """The sweep, its cluster and its workers killed at once (SIGKILL to the process
    group) while running: the dask scratch folder and the workers' unpacked systems
    stay, marked; the next command removes them."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = _orchestrate(["sweep", str(arm2_ssp), "--grid", "planner.order=3,5",
                         "--grid", "rotation.P=9:11:20", "--stop-time", "1",
                         "--workers", "1", "-q", "-o", str(tmp_path / "study")], tmp)

    def running() -> bool:  # the dask folder and a worker's unpacked system are there
        found = [p.name for p in _marked(tmp)]
        return all(any(n.startswith(kind) for n in found)
                   for kind in ("orchestrate_dask_", "orchestrate_sweep_"))

    _wait_for(running, proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=READY_SECONDS)
    deadline = time.monotonic() + READY_SECONDS
    while subprocess.run(["pgrep", "-g", str(proc.pid)], capture_output=True).returncode == 0:
        assert time.monotonic() < deadline, "the killed group still runs"
        time.sleep(0.05)
    assert any(p.name.startswith("orchestrate_dask_") and (p / "dask-scratch-space").is_dir()
               for p in _marked(tmp))
    again = _orchestrate(["compare", str(tmp_path / "x.csv"), str(tmp_path / "x.csv")], tmp)
    again.communicate(timeout=READY_SECONDS)
    assert again.returncode == 2
    assert names(tmp) == []


@pytest.mark.integration
def test_a_worker_killed_mid_case_leaves_no_folder(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every attempt of the case kills its worker (``os._exit`` in the FMU); each
    replacement worker reaps the unpacked system of the one before. What the last one
    left is reaped by the next start."""
    import orchestrator
    from tests.support.hazard_runs import hazard_system

    tmp = tmp_path / "tmp"
    tmp.mkdir()
    system = tmp_path / "hazard"
    hazard_system(system)
    monkeypatch.setenv("TMPDIR", str(tmp))
    monkeypatch.setattr(tempfile, "tempdir", None)  # this process: TMPDIR again
    monkeypatch.setattr(scratch, "_LAST_REAP", None)
    monkeypatch.setenv("COHAZARD_CRASH", "exit")
    monkeypatch.setenv("COHAZARD_AT", "0.05")
    table = orchestrator.sweep(system, workers=1, stop_time=0.1,
                               output_dir=tmp_path / "study", progress=False)
    assert table.iloc[0]["error"].startswith("its worker process died each time")  # 4 times
    assert len([p for p in tmp.iterdir() if p.name.startswith("orchestrate_sweep_")]) <= 1
    assert not any(p.name.startswith("orchestrate_dask_") for p in tmp.iterdir())
    monkeypatch.setattr(scratch, "_LAST_REAP", None)
    scratch.reap_at_start()
    assert names(tmp) == []


# -- dask's scratch space ------------------------------------------------------------------

def test_dask_scratch_is_a_marked_folder_for_the_sweep(base: Path) -> None:
    import dask

    before = dask.config.get("temporary-directory", None)
    with scratch.dask_scratch() as folder:
        assert folder is not None and folder.parent == base
        assert folder.name.startswith("orchestrate_dask_")
        assert scratch.read_owner(folder) == scratch.this_process()
        assert dask.config.get("temporary-directory") == str(folder)
        (folder / "dask-scratch-space" / "worker-x").mkdir(parents=True)
    assert not folder.exists() and names(base) == []
    assert dask.config.get("temporary-directory", None) == before


def test_dask_scratch_leaves_external_clusters_and_a_user_setting_alone(
        base: Path, tmp_path: Path) -> None:
    import dask

    with scratch.dask_scratch(local=False) as folder:
        assert folder is None and dask.config.get("temporary-directory", None) is None
    with dask.config.set({"temporary-directory": str(tmp_path)}):
        with scratch.dask_scratch() as folder:
            assert folder is None and dask.config.get("temporary-directory") == str(tmp_path)
    assert names(base) == []

