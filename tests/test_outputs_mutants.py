"""Exact answers for the result-file helpers of ``orchestrator.result_files`` that the
end-to-end tests of ``test_outputs.py`` leave loose (found by mutation testing)."""

from __future__ import annotations

import errno
import os
import stat
import time
from pathlib import Path

import pytest

from orchestrator import result_files as outputs
from orchestrator.errors import OutputError, UsageError


@pytest.mark.parametrize(("code", "reason"), [
    (errno.ENOSPC, "the disk is full (no space left on device)"),
    (errno.EDQUOT, "the disk quota is exhausted"),
    (errno.EFBIG, "the file is larger than this system allows (file size limit)"),
    (errno.EACCES, "permission denied"),
    (errno.EROFS, "the file system is read-only"),
    (errno.EISDIR, "it is a folder"),
    (errno.ENOENT, "no such file or folder"),
])
def test_every_known_os_error_has_its_own_sentence(code: int, reason: str) -> None:
    err = OSError(code, "system text", "/data/own.csv")
    assert outputs.describe_os_error(err) == f"/data/own.csv: {reason}"
    assert outputs.describe_os_error(err, Path("/x/given.csv")) == f"/x/given.csv: {reason}"


def test_an_os_error_without_a_file_or_a_code_still_reads_as_a_sentence() -> None:
    assert outputs.describe_os_error(OSError(errno.EIO, "Input/output error")) == \
        "file: Input/output error"
    assert outputs.describe_os_error(OSError("odd failure")) == "file: odd failure"


def test_is_stream_tells_devices_from_files_folders_and_missing_paths(tmp_path: Path) -> None:
    regular = tmp_path / "r.csv"
    regular.write_text("")
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    assert outputs.is_stream(Path("/dev/null")) is True
    assert outputs.is_stream(fifo) is True
    assert outputs.is_stream(regular) is False
    assert outputs.is_stream(tmp_path) is False
    assert outputs.is_stream(tmp_path / "missing.csv") is False


def test_a_published_file_has_the_usual_permissions_and_counts_rows(tmp_path: Path) -> None:
    out = tmp_path / "new" / "deeper" / "r.csv"  # the folders are created
    rows = outputs.RowFile(out)
    assert rows.partial.parent == out.parent
    assert rows.partial.name.startswith("r.csv.") and rows.partial.name.endswith(".part")
    assert (rows.size, rows.rows, rows.streamed) == (0, 0, False)
    rows.write(b"ab\n")
    rows.write(b"cde\n")
    assert (rows.size, rows.rows) == (7, 2)
    assert rows.publish() == out
    assert rows.publish() == out  # idempotent
    assert out.read_bytes() == b"ab\ncde\n"
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~outputs._UMASK
    with pytest.raises(AssertionError, match="^write after publish$"):
        rows.write(b"x\n")


def test_a_row_file_that_cannot_be_created_names_the_output(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(OutputError) as caught:
        outputs.RowFile(blocker / "r.csv")  # its folder is a regular file
    assert str(caught.value).startswith(f"{blocker / 'r.csv'}: ")
    assert str(caught.value).endswith("; cannot create it")


def test_a_failed_first_write_keeps_zero_lines_one_line_is_singular(tmp_path: Path,
                                                                    monkeypatch) -> None:
    rows = outputs.RowFile(tmp_path / "r.csv")
    rows.write(b"head\n")

    def full(fd: int, data) -> int:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(outputs.os, "write", full)
    with pytest.raises(OutputError, match=r"; writing stopped, the 1 complete line kept$"):
        rows.write(b"row\n")
    empty = outputs.RowFile(tmp_path / "e.csv")
    with pytest.raises(OutputError, match=r"; writing stopped, the 0 complete lines kept$"):
        empty.write(b"row\n")
    assert (rows.size, rows.rows) == (5, 1)
    rows.discard()
    empty.discard()


def test_discard_removes_the_temporary_file_and_leaves_the_output(tmp_path: Path) -> None:
    out = tmp_path / "r.csv"
    out.write_text("old\n")
    rows = outputs.RowFile(out)
    rows.write(b"new\n")
    fd = rows._fd
    rows.discard()
    with pytest.raises(OSError, match="Bad file descriptor"):
        os.fstat(fd)  # closed
    rows.discard()  # idempotent
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv"]
    assert out.read_text() == "old\n"
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    reader = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # so that opening to write returns
    try:
        streamed = outputs.RowFile(fifo)
        assert streamed.streamed and streamed.partial == fifo
        streamed.write(b"row\n")
        streamed.discard()  # a stream is never unlinked
        assert stat.S_ISFIFO(os.stat(fifo).st_mode)
        assert os.read(reader, 100) == b"row\n"
    finally:
        os.close(reader)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pipe", "r.csv"]


def test_a_failed_rename_says_where_the_rows_are(tmp_path: Path, monkeypatch) -> None:
    rows = outputs.RowFile(tmp_path / "r.csv")
    rows.write(b"row\n")

    def refuse(src, dst) -> None:
        raise OSError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(outputs.os, "replace", refuse)
    with pytest.raises(OutputError) as caught:
        rows.publish()
    assert str(caught.value) == (f"{tmp_path / 'r.csv'}: permission denied; the rows are in "
                                 f"{rows.partial}")
    assert rows.partial.read_bytes() == b"row\n"


def test_write_atomically_replaces_the_file_whole(tmp_path: Path) -> None:
    path = tmp_path / "r.run.json"
    path.write_text("old\n")
    assert outputs.write_atomically(path, b"new\n") == path
    assert path.read_bytes() == b"new\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.run.json"]


def test_write_atomically_cleans_up_after_any_exception(tmp_path: Path, monkeypatch) -> None:
    path = tmp_path / "r.run.json"

    def interrupted(fd: int, data) -> int:
        raise KeyboardInterrupt

    monkeypatch.setattr(outputs.os, "write", interrupted)
    with pytest.raises(KeyboardInterrupt):
        outputs.write_atomically(path, b"new\n")
    assert list(tmp_path.iterdir()) == []


def test_a_held_lock_names_the_owner_and_a_released_one_is_gone(tmp_path: Path) -> None:
    out = tmp_path / "sub" / "deeper" / "r.csv"  # the folders are created
    lock = outputs.OutputLock(out)
    assert lock.lock_path == tmp_path / "sub" / "deeper" / ".r.csv.lock"
    assert lock.wait is False
    with lock:
        assert lock.lock_path.read_text() == f"{os.getpid()}\n"
        assert stat.S_IMODE(lock.lock_path.stat().st_mode) == 0o666 & ~outputs._UMASK
        with pytest.raises(UsageError) as caught:
            outputs.OutputLock(out).acquire()
        assert str(caught.value) == (f"{out}: another run is writing this output (process "
                                     f"{os.getpid()}); wait for it or choose another -o")
    assert not lock.lock_path.exists()
    lock.release()  # idempotent
    with outputs.OutputLock(out, wait=True) as again:  # free: taken at once
        assert again.wait is True and again.lock_path.exists()


def test_a_lock_file_without_an_owner_is_refused_without_a_process(tmp_path: Path) -> None:
    import fcntl

    out = tmp_path / "r.csv"
    lock_path = tmp_path / ".r.csv.lock"
    fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)  # held, empty: an owner that wrote nothing yet
        with pytest.raises(UsageError) as caught:
            outputs.OutputLock(out).acquire()
        assert str(caught.value) == (f"{out}: another run is writing this output; wait for "
                                     "it or choose another -o")
    finally:
        os.close(fd)


def test_a_lock_file_replaced_meanwhile_is_locked_anew(tmp_path: Path, monkeypatch) -> None:
    out = tmp_path / "r.csv"
    lock = outputs.OutputLock(out)
    real_flock = outputs.fcntl.flock
    calls = []

    def flock_then_replace(fd: int, op: int) -> None:
        real_flock(fd, op)
        calls.append(fd)
        if len(calls) == 1:  # the previous owner removes the file just locked
            lock.lock_path.unlink()
            lock.lock_path.write_text("")

    monkeypatch.setattr(outputs.fcntl, "flock", flock_then_replace)
    lock.acquire()
    assert len(calls) == 2
    assert os.fstat(lock._fd).st_ino == os.stat(lock.lock_path).st_ino
    assert lock.lock_path.read_text() == f"{os.getpid()}\n"
    lock.release()


def test_check_outputs_messages_name_the_label_and_the_other_file(tmp_path: Path) -> None:
    source = tmp_path / "in.ssv"
    source.write_text("")
    out = tmp_path / "r.csv"
    with pytest.raises(UsageError) as caught:
        outputs.check_outputs([("-o", tmp_path)], [])
    assert str(caught.value) == f"-o {tmp_path}: is a folder; give a file name"
    with pytest.raises(UsageError) as caught:
        outputs.check_outputs([("-o", out), ("run record", source)], [out.parent / "x", source])
    assert str(caught.value) == (f"run record {source}: is an input of the run ({source}); "
                                 "refusing to overwrite it")
    with pytest.raises(UsageError) as caught:
        outputs.check_outputs([("-o", out), ("plot", tmp_path / "." / "r.csv")], [])
    assert str(caught.value) == (f"plot {tmp_path / '.' / 'r.csv'}: is also the -o; choose "
                                 "different names")
    outputs.check_outputs([("-o", out), ("run record", tmp_path / "r.run.json")],
                          iter([source]))  # distinct, and a one-shot iterable of inputs


def test_input_files_of_a_folder_an_ssd_and_an_archive(tmp_path: Path) -> None:
    (tmp_path / "SystemStructure.ssd").write_text(
        '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/'
        'SystemStructureDescription" name="s" version="1.0"><ssd:System name="s"/>'
        "</ssd:SystemStructureDescription>")
    sets = [tmp_path / "p.ssv"]
    assert outputs.input_files(tmp_path, sets) == [tmp_path / "SystemStructure.ssd",
                                                   tmp_path / "p.ssv"]
    assert outputs.input_files(tmp_path / "SystemStructure.ssd") == \
        [tmp_path / "SystemStructure.ssd"]
    assert outputs.input_files(tmp_path / "a.ssp", sets) == [tmp_path / "a.ssp",
                                                            tmp_path / "p.ssv"]


def test_claimed_holds_every_lock_and_releases_them(tmp_path: Path) -> None:
    paths = [tmp_path / "a.csv", tmp_path / "b.csv"]
    with outputs.claimed(paths):
        assert sorted(p.name for p in tmp_path.iterdir()) == [".a.csv.lock", ".b.csv.lock"]
        with pytest.raises(UsageError, match="another run is writing this output"):
            outputs.OutputLock(paths[1]).acquire()
    assert list(tmp_path.iterdir()) == []


def test_a_lock_with_wait_blocks_until_the_owner_releases_it(tmp_path: Path) -> None:
    import threading

    out = tmp_path / "r.csv"
    owner = outputs.OutputLock(out)
    owner.acquire()
    releaser = threading.Timer(0.2, owner.release)  # [s]
    started = time.monotonic()
    releaser.start()
    try:
        with outputs.OutputLock(out, wait=True) as waiter:  # refused at once without wait
            # Not before the owner's release (the timer fires after 0.2 s at the earliest;
            # whether its thread has finished returning by now is a race, not checked).
            assert time.monotonic() - started >= 0.2 and waiter.lock_path.exists()
    finally:
        releaser.join()
    assert not owner.lock_path.exists()


def test_an_owner_that_is_not_ascii_is_shown_replaced(tmp_path: Path) -> None:
    import fcntl

    out = tmp_path / "r.csv"
    fd = os.open(tmp_path / ".r.csv.lock", os.O_RDWR | os.O_CREAT, 0o666)
    try:
        os.write(fd, b"\xff12\n")
        fcntl.flock(fd, fcntl.LOCK_EX)
        with pytest.raises(UsageError) as caught:
            outputs.OutputLock(out).acquire()
        assert f"{out}: another run is writing this output (process \ufffd12); " in \
            str(caught.value)
    finally:
        os.close(fd)


def test_a_lock_file_removed_meanwhile_is_made_and_locked_anew(tmp_path: Path,
                                                               monkeypatch) -> None:
    out = tmp_path / "r.csv"
    lock = outputs.OutputLock(out)
    real_flock = outputs.fcntl.flock
    calls = []

    def flock_then_remove(fd: int, op: int) -> None:
        real_flock(fd, op)
        calls.append(fd)
        if len(calls) == 1:  # the previous owner releases: its file is gone
            lock.lock_path.unlink()

    monkeypatch.setattr(outputs.fcntl, "flock", flock_then_remove)
    lock.acquire()
    assert len(calls) == 2
    assert os.fstat(lock._fd).st_ino == os.stat(lock.lock_path).st_ino
    lock.release()


def test_release_of_a_lock_file_someone_removed_is_quiet(tmp_path: Path) -> None:
    lock = outputs.OutputLock(tmp_path / "r.csv")
    lock.acquire()
    lock.lock_path.unlink()
    lock.release()
    assert list(tmp_path.iterdir()) == []


def test_input_files_read_references_of_an_ssd_only(tmp_path: Path) -> None:
    ssd_text = ('<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/'
                'SystemStructureDescription" name="s" version="1.0"><ssd:System name="s">'
                '<ssd:Elements><ssd:Component name="a" source="a.fmu"/></ssd:Elements>'
                "</ssd:System></ssd:SystemStructureDescription>")
    (tmp_path / "sys.SSD").write_text(ssd_text)
    (tmp_path / "sys.xml").write_text(ssd_text)
    assert outputs.input_files(tmp_path / "sys.SSD") == [tmp_path / "sys.SSD",
                                                         tmp_path / "a.fmu"]
    assert outputs.input_files(tmp_path / "sys.xml") == [tmp_path / "sys.xml"]
    assert outputs.input_files(tmp_path / "missing.ssd") == [tmp_path / "missing.ssd"]


def test_a_failed_cut_back_still_reports_the_write_error(tmp_path: Path, monkeypatch) -> None:
    rows = outputs.RowFile(tmp_path / "r.csv")

    def full(fd: int, data) -> int:
        raise OSError(errno.ENOSPC, "No space left on device")

    def no_truncate(fd: int, size: int) -> None:
        raise OSError(errno.EIO, "Input/output error")

    monkeypatch.setattr(outputs.os, "write", full)
    monkeypatch.setattr(outputs.os, "ftruncate", no_truncate)
    with pytest.raises(OutputError, match=r"the disk is full .*; writing stopped, the 0 "):
        rows.write(b"row\n")
    rows.discard()


def test_a_lock_never_acquired_releases_quietly(tmp_path: Path) -> None:
    lock = outputs.OutputLock(tmp_path / "r.csv")
    lock.release()
    assert list(tmp_path.iterdir()) == []
