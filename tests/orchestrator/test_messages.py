"""Messages say where and why in one line: SSD errors inside an archive name
``archive.ssp:member:LINE`` (never the temporary folder), an invalid model description
gives its reason, an FMU's exception text is kept whole, argparse errors are one line
with a ``--help`` hint, an OS error names the file and says what happened."""

from __future__ import annotations

import errno
import re
import shutil
import zipfile
from pathlib import Path

import pytest

from fmus.build import FmuSource, build_fmu
from orchestrator import cli
from orchestrator.errors import InputError, SimulationError, SspFormatError, SystemCheckError
from orchestrator.run import check, run_ssp
from orchestrator.settings import RunSettings
from tests.support.ssp_helpers import build_test_fmus, component, connection, write_ssd, write_ssv

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return build_test_fmus(tmp_path_factory.mktemp("fmus"))


def _folder(root: Path, fmus: dict[str, Path]) -> Path:
    folder = root / "sys"
    (folder / "resources").mkdir(parents=True)
    for name in ("CoRamp", "CoGain"):
        shutil.copy(fmus[name], folder / "resources" / f"{name}.fmu")
    write_ssv(folder / "set.ssv", {"gain.k": 2.0})
    bindings = ('<ssd:ParameterBindings><ssd:ParameterBinding source="set.ssv"/>'
                "</ssd:ParameterBindings>")
    write_ssd(folder, [component("ramp", "CoRamp"), component("gain", "CoGain")],
              [connection("ramp.y", "gain.u")], system_bindings=bindings, step_size=0.1)
    return folder


def _pack(folder: Path) -> Path:
    target = folder.with_suffix(".ssp")
    with zipfile.ZipFile(target, "w") as packed:
        for path in sorted(folder.rglob("*")):
            packed.write(path, path.relative_to(folder).as_posix())
    return target


def _line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


@pytest.mark.parametrize(("edit", "needle", "expected"), [
    # not well-formed: the line of the broken tag
    (lambda t: t.replace("<ssd:Elements>", "<ssd:Elements><broken>"), None,
     r"sys\.ssp:SystemStructure\.ssd:\d+: not well-formed XML"),
    (lambda t: t.replace("<ssd:Elements>", "<ssd:Elements><ssd:Bogus/>"), None,
     r"sys\.ssp:SystemStructure\.ssd: invalid against the SSP 1\.0 schema .* line \d+"),
    (lambda t: t.replace('name="gain"', 'name="ramp"'), 'name="ramp" source="resources/CoGain',
     r"sys\.ssp:SystemStructure\.ssd:{line}: duplicate component name 'ramp'"),
    (lambda t: t.replace("resources/CoGain.fmu", "resources/Missing.fmu"), "Missing.fmu",
     r"sys\.ssp:SystemStructure\.ssd:{line}: component 'gain': FMU 'Missing\.fmu' not found"),
])
def test_ssd_errors_in_an_archive_name_archive_member_and_line(tmp_path: Path, fmus, edit,
                                                               needle, expected) -> None:
    folder = _folder(tmp_path, fmus)
    ssd = folder / "SystemStructure.ssd"
    ssd.write_text(edit(ssd.read_text()))
    if needle is not None:
        expected = expected.format(line=_line_of(ssd.read_text(), needle))
    with pytest.raises(InputError) as caught:
        check(_pack(folder))
    message = str(caught.value)
    assert re.match(expected, message), message
    assert "orchestrate_" not in message  # no temporary folder


def test_ssv_errors_in_an_archive_name_the_archive_member(tmp_path: Path, fmus) -> None:
    folder = _folder(tmp_path, fmus)
    (folder / "set.ssv").write_text((folder / "set.ssv").read_text().replace(
        "<ssv:Parameters>", "<ssv:Parameters><ssv:Bogus/>"))
    with pytest.raises(SspFormatError, match=r"^sys\.ssp:set\.ssv: invalid against the SSP 1\.0 "
                                             r"schema SystemStructureParameterValues\.xsd"):
        check(_pack(folder))


def test_an_invalid_model_description_gives_its_reason(tmp_path: Path, fmus) -> None:
    folder = _folder(tmp_path, fmus)
    fmu = folder / "resources" / "CoGain.fmu"
    with zipfile.ZipFile(fmus["CoGain"]) as old, zipfile.ZipFile(fmu, "w") as new:
        for info in old.infolist():
            data = old.read(info)
            if info.filename == "modelDescription.xml":
                data = data.replace(b"<ModelVariables>", b"<ModelVariables><Bogus/>")
            new.writestr(info.filename, data)
    with pytest.raises(SystemCheckError) as caught:
        check(folder)
    message = str(caught.value)
    assert "component 'gain': invalid FMU 'CoGain.fmu': modelDescription.xml is invalid: " \
           "ERROR (line " in message
    assert "Element 'Bogus': This element is not expected" in message


def test_an_fmu_exception_text_is_kept_whole(tmp_path: Path) -> None:
    source = tmp_path / "src"
    source.mkdir()
    reason = ("the bearing model diverged\n  at joint 3: friction coefficient 7.5 exceeds "
              "the table's last entry 2.0; " + "detail " * 40)
    (source / "CoRaise.py").write_text(f'''
from conforming_slave import ConformingSlave


class CoRaise(ConformingSlave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.t = 0.0
        self.declare("y", "output", unit="s", depends_on=(), getter=lambda: self.t)

    def do_step(self, current_time, step_size):
        if current_time + step_size > 0.25:
            raise ValueError({reason!r})
        self.t = current_time + step_size
        return True
''')
    folder = tmp_path / "sys"
    build_fmu(FmuSource("CoRaise", source, ()), folder / "resources")
    write_ssd(folder, [component("r", "CoRaise")], [], step_size=0.1)
    with pytest.raises(SimulationError) as caught:
        run_ssp(folder, RunSettings())
    assert str(caught.value).endswith("ValueError: " + " ".join(reason.split()))


@pytest.mark.parametrize(("argv", "prog", "problem"), [
    (["run"], "orchestrate run", "the following arguments are required: path"),
    (["--bogus"], "orchestrate", "the following arguments are required: command"),
    (["x.ssp", "--stop-time", "soon"], "orchestrate run",
     "argument --stop-time: 'soon' is not a number"),
    (["validate", "x.ssp", "--wrong"], "orchestrate", "unrecognized arguments: --wrong"),
    (["x.ssp", "--algorithm", "rk4"], "orchestrate run", "argument --algorithm: invalid "
     "choice: 'rk4' (choose from 'gauss-seidel', 'jacobi')"),
])
def test_argparse_errors_are_one_line_with_a_help_hint(capsys, argv, prog, problem) -> None:
    with pytest.raises(SystemExit) as caught:
        cli.main(argv)
    assert caught.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == f"{prog}: error: {problem} (see '{prog} --help')\n"


def test_an_os_error_names_the_file_and_says_what_happened(monkeypatch, capsys) -> None:
    def full(args) -> int:
        raise OSError(errno.ENOSPC, "No space left on device", "/data/build/CoGain.fmu")

    monkeypatch.setattr(cli, "_cmd_build", full)
    assert cli.main(["build", "--dest", "/data/build"]) == 2
    assert capsys.readouterr().err == ("orchestrate: error: /data/build/CoGain.fmu: the disk "
                                       "is full (no space left on device)\n")
