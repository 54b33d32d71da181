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
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from orchestrator import cli
from orchestrator import result_files as outputs_module
from orchestrator.master import RunInfo, RunSummary
from orchestrator.observers import CsvWriter
from orchestrator.result_files import OutputError, OutputLock
from tests.ssp_helpers import build_test_fmus, component, connection, write_ssd, write_ssv

REPO = Path(__file__).resolve().parents[1]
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
