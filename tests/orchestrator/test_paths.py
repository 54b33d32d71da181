"""The main job runs under any TMPDIR and from any input or output path: unicode,
spaces, ``#``, ``%``, percent-encoded look-alikes and bytes that are not UTF-8.

FMUs receive their resource folder as a percent-encoded ``file:`` URI, which pythonfmu
0.7.0 decodes wrongly (a crash inside fmi2Instantiate): the orchestrator unpacks FMUs
under a base folder whose path is plain ASCII. lxml cannot encode a file name (or the
current folder) that is not UTF-8: files are parsed from their bytes."""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest

from orchestrator.ssp.archive import is_plain_path, private_tempdir

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[2]
# Folder-name parts that broke runs: unicode, URI delimiters, an escape look-alike,
# a space, a byte that is not UTF-8 (surrogate-escaped, as Python sees it).
NAMES = ["ü", "a#b", "x%20y", "%C3%BC", "sp ace", os.fsdecode(b"\xff")]


def _orchestrate(args: list[str | Path], tmpdir: Path, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, TMPDIR=str(tmpdir), PYTHONIOENCODING="utf-8:strict")
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *map(str, args)],
                          capture_output=True, env=env, cwd=cwd, timeout=300)


def _rows(path: Path) -> list[list[str]]:
    with open(path, newline="") as handle:
        return list(csv.reader(handle))


@pytest.mark.parametrize("name", NAMES)
def test_run_under_an_odd_tmpdir_from_an_odd_path(tmp_path: Path, arm2_ssp: Path,
                                                  name: str) -> None:
    tmpdir = tmp_path / f"tmp {name}"
    inputs = tmp_path / f"in {name}"
    tmpdir.mkdir()
    inputs.mkdir()
    archive = shutil.copy(arm2_ssp, inputs / f"arm2 {name}.ssp")
    out = inputs / f"out {name}.csv"
    proc = _orchestrate([archive, "--stop-time", "0.01", "--step-size", "0.001", "-o", out],
                        tmpdir, inputs)
    assert proc.returncode == 0, proc.stderr.decode(errors="replace")
    assert b"Traceback" not in proc.stderr
    rows = _rows(out)
    assert rows[0][0] == "time" and len(rows) == 12  # t = 0, 0.001, ..., 0.01
    assert os.fsencode(out) in proc.stdout  # the summary prints the name as given
    assert list(tmpdir.iterdir()) == []  # nothing left behind


@pytest.mark.parametrize("name", [NAMES[0], NAMES[1], NAMES[-1]])
def test_validate_an_unpacked_folder_and_an_ssd_at_an_odd_path(tmp_path: Path, arm2_ssp: Path,
                                                               name: str) -> None:
    folder = tmp_path / f"sys {name}"
    with zipfile.ZipFile(arm2_ssp) as packed:
        packed.extractall(folder)
    for target in (folder, folder / "SystemStructure.ssd"):
        proc = _orchestrate(["validate", target, "--no-initialize"], tmp_path, folder)
        assert proc.returncode == 0, proc.stderr.decode(errors="replace")
        assert b": valid: 6 components" in proc.stdout


def test_private_tempdir_keeps_a_plain_tmpdir_and_avoids_an_odd_one(tmp_path: Path,
                                                                    monkeypatch) -> None:
    plain = tmp_path / "plain_tmp"
    plain.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(plain))
    made = private_tempdir("t_")
    assert made.parent == plain
    odd = tmp_path / "odd ü#%20"
    odd.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(odd))
    made2 = private_tempdir("t_")
    assert is_plain_path(made2) and made2.parent != odd and list(odd.iterdir()) == []
    shutil.rmtree(made)  # it holds its owner marker
    shutil.rmtree(made2)


@pytest.mark.parametrize(("path", "plain"), [
    ("/tmp/pytest-of-root/x_1.2+3-4", True), ("/tmp/ü", False), ("/tmp/a b", False),
    ("/tmp/a#b", False), ("/tmp/a%20b", False), ("/tmp/a;b", False),
])
def test_is_plain_path(path: str, plain: bool) -> None:
    assert is_plain_path(path) is plain


def test_run_an_unpacked_folder_whose_name_is_not_utf8(tmp_path: Path, arm2_ssp: Path) -> None:
    """The run record lists the parameter-set files of the SSD: they are found from the
    SSD's bytes, since lxml cannot take a file name with a byte that is not UTF-8."""
    from orchestrator.provenance import parameter_set_files

    folder = tmp_path / f"sys {NAMES[-1]}"
    with zipfile.ZipFile(arm2_ssp) as packed:
        packed.extractall(folder)
    sets = parameter_set_files(folder / "SystemStructure.ssd")
    assert sets and all(p.suffix == ".ssv" and p.is_file() for p in sets)
    out = tmp_path / "out.csv"
    proc = _orchestrate([folder, "--stop-time", "0.01", "-o", out], tmp_path, tmp_path)
    assert proc.returncode == 0 and b"Traceback" not in proc.stderr, proc.stderr.decode(
        errors="replace")
    assert len(_rows(out)) == 3  # the header, t = 0 and t = 0.01 (one 10-ms step)
