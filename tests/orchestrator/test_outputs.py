"""Result files: a reader never sees two runs mixed, an output that is an input is
refused, a second run on the same output is refused, a full disk names the file and
keeps every complete row."""

from __future__ import annotations

import errno
import json
import os
import resource
import shutil
import signal
import stat
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from orchestrator import cli
from orchestrator import result_files as outputs
from orchestrator import result_files as outputs_module
from orchestrator.errors import UsageError
from orchestrator.master import RunInfo, RunSummary
from orchestrator.observers import CsvWriter
from orchestrator.result_files import OutputError, OutputLock
from tests.support.ssp_helpers import build_test_fmus, component, connection, write_ssd, write_ssv

REPO = Path(__file__).resolve().parents[2]
INFO = RunInfo(0.0, 1.0, 0.1, "test", "jacobi")


@pytest.fixture(scope="module")
def system(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """ramp -> gain (k from set.ssv), 0..1 s in steps of 0.1 s, as a folder."""
    folder = tmp_path_factory.mktemp("sys")
    (folder / "resources").mkdir()
    for path in build_test_fmus(tmp_path_factory.mktemp("fmus")).values():
        shutil.copy(path, folder / "resources" / path.name)
    write_ssv(folder / "set.ssv", {"gain.k": 2.0})
    bindings = ('<ssd:ParameterBindings><ssd:ParameterBinding source="set.ssv"/>'
                "</ssd:ParameterBindings>")
    write_ssd(folder, [component("ramp", "CoRamp"), component("gain", "CoGain")],
              [connection("ramp.y", "gain.u")], system_bindings=bindings, step_size=0.1)
    return folder


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


# -- the writer: temporary name, published however the run ends ---------------------------

def test_rows_go_to_a_temporary_file_until_the_run_ends(tmp_path: Path) -> None:
    out = tmp_path / "r.csv"
    out.write_text("previous run\n")
    writer = CsvWriter(out)
    writer.start(["a"], INFO)
    writer.record(0.0, [1.5])
    partial = [p for p in tmp_path.iterdir() if p.name.endswith(".part")]
    assert out.read_text() == "previous run\n"  # a reader sees the old file whole
    assert len(partial) == 1 and partial[0].read_text() == '"time","a"\n0,1.5\n'  # flushed
    writer.finish(RunSummary(INFO))
    assert out.read_text() == '"time","a"\n0,1.5\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv"]


def test_rows_of_a_failed_run_land_under_the_output_name(tmp_path: Path) -> None:
    out = tmp_path / "r.csv"
    writer = CsvWriter(out)
    writer.start(["a"], INFO)
    writer.record(0.0, [1.0])
    writer.record(0.1, [2.0])
    writer.fail(RuntimeError("component failed"), RunSummary(INFO))
    assert _lines(out) == ['"time","a"', "0,1", "0.10000000000000001,2"]
    writer.close()  # idempotent: the CLI's safety net after fail()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv"]


def test_a_full_disk_keeps_every_complete_row_and_names_the_file(tmp_path: Path,
                                                                 monkeypatch) -> None:
    out = tmp_path / "r.csv"
    real_write = os.write
    budget = {"bytes": len('"time","a"\n0,1\n') + 3}  # the header, one row, 3 bytes

    def write(fd: int, data) -> int:
        if budget["bytes"] <= 0:
            raise OSError(errno.ENOSPC, "No space left on device")
        chunk = bytes(data)[:budget["bytes"]]  # a partial write, as a filling disk gives
        budget["bytes"] -= len(chunk)
        return real_write(fd, chunk)

    writer = CsvWriter(out)
    monkeypatch.setattr(outputs_module.os, "write", write)
    writer.start(["a"], INFO)
    writer.record(0.0, [1.0])
    with pytest.raises(OutputError, match=rf"^{tmp_path}/r\.csv: the disk is full \(no space "
                                          r"left on device\); writing stopped, the 2 complete "
                                          r"lines kept$"):
        writer.record(0.1, [2.0])
    writer.fail(RuntimeError(), RunSummary(INFO))
    assert out.read_text() == '"time","a"\n0,1\n'  # the partial third row was cut off


# -- the command line ----------------------------------------------------------------------

@pytest.mark.parametrize(("output", "extra"), [
    ("sys.ssp", []), ("sys/SystemStructure.ssd", []), ("sys/set.ssv", []),
    ("p.ssv", ["--parameter-set", "p.ssv"]),
    ("x.csv", ["--plot", "sys/SystemStructure.ssd"]),
    ("set.csv", ["--plot", "set.csv"]),
    ("p.csv", ["--parameter-set", "p.run.json"]),  # the run record would overwrite it
    ("sys", []),  # a folder
])
def test_an_output_that_is_an_input_is_refused(tmp_path: Path, system: Path, capsys,
                                               monkeypatch, output: str,
                                               extra: list[str]) -> None:
    shutil.copytree(system, tmp_path / "sys")
    write_ssv(tmp_path / "p.ssv", {"gain.k": 3.0})
    write_ssv(tmp_path / "p.run.json", {"gain.k": 3.0})
    with zipfile.ZipFile(tmp_path / "sys.ssp", "w") as zf:
        for path in (tmp_path / "sys").rglob("*"):
            zf.write(path, path.relative_to(tmp_path / "sys").as_posix())
    source = "sys.ssp" if output == "sys.ssp" else "sys"
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    monkeypatch.chdir(tmp_path)
    code = cli.main([source, "-o", output, "-q", *extra])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and ("is an input of the run" in err
                                           or "is also the -o" in err
                                           or "-o sys: is a folder" in err), err
    after = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    assert after == before  # nothing written, nothing overwritten


def test_a_second_run_on_a_locked_output_is_refused(tmp_path: Path, system: Path,
                                                    capsys) -> None:
    out = tmp_path / "r.csv"
    out.write_text("the other run's rows\n")
    with OutputLock(out):
        code = cli.main([str(system), "-o", str(out), "-q"])
    err = capsys.readouterr().err
    assert code == 2
    assert f"{out}: another run is writing this output (process {os.getpid()})" in err
    assert out.read_text() == "the other run's rows\n"
    assert cli.main([str(system), "-o", str(out), "-q"]) == 0  # released: runs
    assert len(_lines(out)) == 12  # header, t = 0, 0.1, ..., 1


def test_two_runs_started_at_once_never_leave_a_mix(tmp_path: Path, system: Path) -> None:
    out = tmp_path / "r.csv"
    runs = {"0.5": 7, "1": 12}  # --stop-time -> lines of its CSV (header + rows)
    procs = {stop: subprocess.Popen(
        [sys.executable, "-m", "orchestrator.cli", str(system), "-o", str(out), "-q",
         "--stop-time", stop], cwd=REPO, stderr=subprocess.PIPE, text=True)
        for stop in runs}
    codes = {stop: (proc.wait(timeout=300), proc.stderr.read()) for stop, proc in procs.items()}
    for code, err in codes.values():
        assert code == 0 or (code == 2 and "another run is writing this output" in err), err
    record = json.loads(out.with_suffix(".run.json").read_text())
    winner = [stop for stop, (code, _) in codes.items() if code == 0]
    assert winner
    # The CSV and its record are of one run: the one that published last.
    assert len(_lines(out)) == runs[f"{record['stop_time']:g}"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.csv", "r.run.json"]


def test_a_file_size_limit_exits_2_naming_the_file_with_complete_rows(
        tmp_path: Path, system: Path) -> None:
    out = tmp_path / "r.csv"
    # [B]: beyond the run record and the FMU binaries (about 350 kB), inside the CSV
    # (1.3 MB for 20001 rows)
    limit = 524_288

    def limited() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # EFBIG instead of a kill
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", str(system), "-o",
                           str(out), "-q", "--step-size", "0.0001",
                           "--stop-time", "2"], cwd=REPO,
                          capture_output=True, text=True, preexec_fn=limited, timeout=300)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert lines[0].startswith(f"orchestrate: error: {out}: the file is larger than this "
                               "system allows (file size limit); writing stopped, the ")
    text = out.read_text()
    assert text.endswith("\n") and len(text) <= limit
    rows = [line.split(",") for line in text.splitlines()[1:]]
    assert rows and all(len(row) == len(rows[0]) for row in rows)
    assert [float(row[0]) for row in rows] == pytest.approx([i * 1e-4 for i in range(len(rows))])
    record = json.loads(out.with_suffix(".run.json").read_text())
    assert record["status"] == "failed" and "file size limit" in record["error"]


def test_describe_os_error_names_the_file_and_the_reason() -> None:
    err = OSError(errno.ENOSPC, "No space left on device", "/data/r.csv")
    assert outputs_module.describe_os_error(err) == \
        "/data/r.csv: the disk is full (no space left on device)"
    other = OSError(errno.EIO, "Input/output error", "/data/r.csv")
    assert outputs_module.describe_os_error(other) == "/data/r.csv: Input/output error"


def test_a_record_that_cannot_be_written_leaves_the_old_one_and_names_the_file(
        tmp_path: Path, monkeypatch) -> None:
    record = tmp_path / "r.run.json"
    record.write_text('{"old": true}\n')

    def full(fd: int, data) -> int:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(outputs_module.os, "write", full)
    with pytest.raises(OutputError, match=rf"^{tmp_path}/r\.run\.json: the disk is full "
                                          r"\(no space left on device\); the file was not "
                                          r"changed$"):
        outputs_module.write_atomically(record, b'{"new": true}\n')
    assert record.read_text() == '{"old": true}\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.run.json"]


def test_a_device_output_is_written_in_place_never_replaced(tmp_path: Path) -> None:
    import stat

    device = Path("/dev/null")
    rows = outputs_module.RowFile(device)
    rows.write(b'"time"\n0\n')
    assert rows.publish() == device
    assert stat.S_ISCHR(os.stat(device).st_mode)  # still the device, not a renamed file
    with OutputLock(device), OutputLock(device):  # no lock file beside a device
        assert not Path("/dev/.null.lock").exists()


# == Exact answers for the result-file helpers (orchestrator.result_files) ========================
# Exact answers for the result-file helpers of ``orchestrator.result_files`` that the
# end-to-end tests above leave loose (found by mutation testing).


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
