"""What a run leaves in temporary folders while it loads FMUs: no bytecode of an FMU's
Python sources (they are unpacked into a folder deleted after the run), and no
temporary folder for reading a model description (a file does)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from orchestrator.ssp import archive
from orchestrator.ssp.archive import is_plain_path, private_tempfile, read_fmu_description
from tests.support.ssp_helpers import build_test_fmus, component, connection, write_ssd

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return build_test_fmus(tmp_path_factory.mktemp("fmus"))


def test_a_run_writes_no_bytecode_of_the_fmus_sources(tmp_path: Path, fmus) -> None:
    """With bytecode caching on (PYTHONPYCACHEPREFIX, as a developer machine may have
    it), the orchestrator's own modules are cached, but nothing of the FMUs' unpacked
    sources: without the guard, CoRamp.py and CoGain.py land in the cache under their
    temporary folder's path, where no later run looks."""
    folder = tmp_path / "sys"
    (folder / "resources").mkdir(parents=True)
    for name in ("CoRamp", "CoGain"):
        shutil.copy(fmus[name], folder / "resources" / f"{name}.fmu")
    write_ssd(folder, [component("ramp", "CoRamp"), component("gain", "CoGain")],
              [connection("ramp.y", "gain.u")], step_size=0.5)
    prefix = tmp_path / "pycache"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPYCACHEPREFIX"] = str(prefix)
    done = subprocess.run([sys.executable, "-m", "orchestrator.cli", str(folder), "-q",
                           "-o", str(tmp_path / "out.csv")], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    cached = [p.name for p in prefix.rglob("*.pyc")]
    assert any(name.startswith("master.") for name in cached)  # caching was on
    assert not [name for name in cached if name.startswith(("CoRamp.", "CoGain."))], cached
    assert sys.dont_write_bytecode == ("PYTHONDONTWRITEBYTECODE" in os.environ)


def test_the_bytecode_setting_is_restored_after_loading(tmp_path: Path, fmus,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    import orchestrator

    folder = tmp_path / "sys"
    (folder / "resources").mkdir(parents=True)
    shutil.copy(fmus["CoRamp"], folder / "resources" / "CoRamp.fmu")
    write_ssd(folder, [component("ramp", "CoRamp")], [], step_size=0.5)
    monkeypatch.setattr(sys, "dont_write_bytecode", False)
    from fmpy.fmi2 import FMU2Slave

    during = []
    original = FMU2Slave.instantiate

    def instantiate(self, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
        during.append(sys.dont_write_bytecode)  # while the FMU imports its sources
        return original(self, *args, **kwargs)

    monkeypatch.setattr(FMU2Slave, "instantiate", instantiate)
    orchestrator.simulate(folder, stop_time=0.5)
    assert during == [True]
    assert sys.dont_write_bytecode is False


def test_a_model_description_is_read_without_a_temporary_folder(
        fmus, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    base = tmp_path / "tmp"
    base.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(base))

    def no_folder(*args: object, **kwargs: object) -> str:
        raise AssertionError("a temporary folder was made")

    monkeypatch.setattr(tempfile, "mkdtemp", no_folder)
    description = read_fmu_description(fmus["CoGain"])
    assert description.coSimulation.modelIdentifier == "CoGain"
    assert list(base.iterdir()) == []  # the file is gone too


def test_a_private_file_is_made_in_the_first_plain_writable_folder(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    odd = tmp_path / "tmp ü"  # not plain: skipped
    locked, good = tmp_path / "locked", tmp_path / "good"
    for folder in (odd, locked, good):
        folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(odd))
    path = private_tempfile("orchestrate_md_", ".xml")
    try:
        assert is_plain_path(str(path)) and path.parent != odd
        assert path.name.startswith("orchestrate_md_") and path.suffix == ".xml"
        assert path.read_bytes() == b""
    finally:
        path.unlink()
    real_mkstemp = tempfile.mkstemp

    def mkstemp(*args, dir: str, **kwargs):  # noqa: ANN002, ANN003, ANN202, A002
        if dir == str(locked):
            raise PermissionError(dir)
        return real_mkstemp(*args, dir=dir, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    monkeypatch.setattr(archive, "plain_temp_bases", lambda: iter([str(locked), str(good)]))
    path = private_tempfile("p_", ".s")
    assert path.parent == good and path.name.startswith("p_") and path.suffix == ".s"
    path.unlink()


def test_without_a_plain_folder_the_usual_temporary_folder_is_used(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(archive, "plain_temp_bases", lambda: iter(()))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    path = private_tempfile("orchestrate_md_", ".xml")
    assert path.parent == tmp_path and path.name.startswith("orchestrate_md_")
    assert path.suffix == ".xml" and path.read_bytes() == b""
    path.unlink()


def test_the_plain_folders_are_tried_in_order(tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    """$TMPDIR, /tmp, /var/tmp, /dev/shm, the current folder: each if plain and there."""
    odd = tmp_path / "tmp ü"
    odd.mkdir()
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(odd))
    monkeypatch.chdir(work)
    expected = [base for base in ("/tmp", "/var/tmp", "/dev/shm")
                if os.path.isdir(base) and os.access(base, os.W_OK | os.X_OK)]
    assert list(archive.plain_temp_bases()) == [*expected, str(work)]
    monkeypatch.setattr(tempfile, "tempdir", str(work))
    assert list(archive.plain_temp_bases()) == [str(work), *expected, str(work)]
