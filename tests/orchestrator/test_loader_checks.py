"""Checks of the loader: connector kinds against causalities, FMUs that allow one instance
per process, FMUs without a binary for this platform, result headers with awkward names,
``--plot`` paths refused before the run. Every refusal is one problem line, exit 2."""

from __future__ import annotations

import csv
import shutil
import zipfile
from pathlib import Path

import fmpy
import pytest

import orchestrator
from fmus.build import FmuSource, build_fmu
from orchestrator.check import compare, read_table
from orchestrator.cli import main
from orchestrator.errors import SystemCheckError
from orchestrator.run import check
from tests.support.ssp_helpers import TEST_FMUS, component, connection, write_ssd

pytestmark = pytest.mark.integration

LIBRARY = f"binaries/{fmpy.platform}/CoTypes{fmpy.sharedLibraryExtension}"
WINDOWS = "binaries/win64/CoTypes.dll"  # the builder embeds pythonfmu's win64 binary too


def connector(variable: str, kind: str) -> str:
    var_type = variable.split("_", 1)[1]
    type_element = '<ssc:Enumeration name="Phase"/>' if var_type == "Enumeration" else (
        f"<ssc:{var_type}/>")
    return f'<ssd:Connector name="{variable}" kind="{kind}">{type_element}</ssd:Connector>'


@pytest.fixture(scope="module")
def types_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_fmu(FmuSource("CoTypes", TEST_FMUS, ()), tmp_path_factory.mktemp("cotypes"))


def rewrite_fmu(source: Path, target: Path, *, rename: dict[str, str | None] | None = None,
                description: tuple[str, str] | None = None) -> Path:
    """Copy an FMU, renaming members (``None``: dropping them) and replacing one text of
    its model description."""
    rename = rename or {}
    target.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w") as new:
        for info in old.infolist():
            data = old.read(info.filename)
            name = rename.get(info.filename, info.filename)
            if name is None:
                continue
            if info.filename == "modelDescription.xml" and description is not None:
                text = data.decode()
                assert description[0] in text
                data = text.replace(description[0], description[1]).encode()
            new.writestr(name, data)
    return target


def system(folder: Path, fmu: Path, names: tuple[str, ...] = ("a",), connectors: str = "",
           connections: list[str] | None = None) -> Path:
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    shutil.copy(fmu, folder / "resources" / "CoTypes.fmu")
    elements = [component(name, "CoTypes", connectors=connectors if i == 0 else "")
                for i, name in enumerate(names)]
    return write_ssd(folder, elements, connections or [], stop_time=0.3, step_size=0.1)


def validate(folder: Path, capsys: pytest.CaptureFixture) -> tuple[int, list[str]]:
    code = main(["validate", str(folder)])
    captured = capsys.readouterr()
    return code, (captured.err + captured.out).strip().splitlines()


# -- connector kind ----------------------------------------------------------------------

@pytest.mark.parametrize("variable, kind, causality, expected", [
    ("y_Real", "input", "output", "'output' or 'inout'"),
    ("y_Integer", "parameter", "output", "'output' or 'inout'"),
    ("u_Boolean", "output", "input", "'input' or 'inout'"),
    ("u_String", "parameter", "input", "'input' or 'inout'"),
    ("p_Real", "input", "parameter", "'parameter'"),
    ("p_Enumeration", "output", "parameter", "'parameter'"),
    ("p_String", "calculatedParameter", "parameter", "'parameter'"),
])
def test_connector_kind_contradicting_causality_is_a_problem(
        tmp_path: Path, types_fmu: Path, variable: str, kind: str, causality: str,
        expected: str, capsys: pytest.CaptureFixture) -> None:
    folder = system(tmp_path, types_fmu, connectors=connector(variable, kind))
    code, lines = validate(folder, capsys)
    assert code == 2
    problem = [line for line in lines if "contradicts" in line]
    assert len(problem) == 1 and problem[0].endswith(
        f"connector 'a.{variable}': kind '{kind}' contradicts the FMU variable's causality "
        f"'{causality}' (expected kind {expected})")
    assert "SystemStructure.ssd:" in problem[0]  # file and line


@pytest.mark.parametrize("variable, kind", [
    ("y_Real", "output"), ("y_String", "inout"), ("u_Enumeration", "input"),
    ("u_Integer", "inout"), ("p_Boolean", "parameter")])
def test_consistent_connector_kinds_pass(tmp_path: Path, types_fmu: Path, variable: str,
                                         kind: str) -> None:
    check(system(tmp_path, types_fmu, connectors=connector(variable, kind)))


def test_every_contradicting_connector_is_listed_at_once(tmp_path: Path,
                                                         types_fmu: Path) -> None:
    connectors = connector("y_Real", "input") + connector("u_Real", "output")
    with pytest.raises(SystemCheckError) as caught:
        check(system(tmp_path, types_fmu, connectors=connectors))
    assert sum("contradicts" in p for p in caught.value.problems) == 2


# -- one instance per process ------------------------------------------------------------

@pytest.fixture(scope="module")
def single_instance_fmu(types_fmu: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return rewrite_fmu(types_fmu, tmp_path_factory.mktemp("single") / "CoTypes.fmu",
                       description=('canBeInstantiatedOnlyOncePerProcess="false"',
                                    'canBeInstantiatedOnlyOncePerProcess="true"'))


def test_single_instance_fmu_used_twice_is_refused(tmp_path: Path, single_instance_fmu: Path,
                                                   capsys: pytest.CaptureFixture) -> None:
    folder = system(tmp_path, single_instance_fmu, names=("a", "b", "c"))
    code, lines = validate(folder, capsys)
    assert code == 2
    problem = [line for line in lines if "canBeInstantiatedOnlyOncePerProcess" in line]
    assert len(problem) == 1 and problem[0].endswith(
        "components 'a', 'b', 'c' all instantiate FMU 'CoTypes.fmu', which declares "
        'canBeInstantiatedOnlyOncePerProcess="true" (one instance per process)')
    out = tmp_path / "out.csv"
    assert main([str(folder), "-o", str(out), "-q"]) == 2 and not out.exists()


def test_single_instance_fmu_used_once_runs(tmp_path: Path, single_instance_fmu: Path) -> None:
    result = orchestrator.simulate(system(tmp_path, single_instance_fmu))
    assert result.status == "completed" and list(result["a.count"]) == [0, 1, 2, 3]


# -- binaries for this platform ------------------------------------------------------------

@pytest.mark.parametrize("rename, has", [
    ({LIBRARY: None, WINDOWS: None}, "it has no binaries"),
    ({LIBRARY: None}, "it has binaries for win64"),
    ({LIBRARY: "binaries/darwin64/CoTypes.dylib"}, "it has binaries for darwin64, win64"),
    ({LIBRARY: f"binaries/{fmpy.platform}/Other{fmpy.sharedLibraryExtension}"},
     f"it has binaries for {fmpy.platform}, win64"),
])
def test_fmu_without_a_binary_for_this_platform_fails_validate(
        tmp_path: Path, types_fmu: Path, rename: dict[str, str | None], has: str,
        capsys: pytest.CaptureFixture) -> None:
    fmu = rewrite_fmu(types_fmu, tmp_path / "fmu" / "CoTypes.fmu", rename=rename)
    with zipfile.ZipFile(types_fmu) as archive:
        assert {LIBRARY, WINDOWS} <= set(archive.namelist())  # the original has both
    folder = system(tmp_path / "sys", fmu)
    code, lines = validate(folder, capsys)
    assert code == 2
    problem = [line for line in lines if "no binary" in line]
    assert len(problem) == 1 and problem[0].endswith(
        f"component 'a': FMU 'CoTypes.fmu' has no binary for this platform ({fmpy.platform}): "
        f"'{LIBRARY}' is missing; {has}")


# -- result headers with awkward names -----------------------------------------------------

@pytest.mark.parametrize("names", [('a"b', "c,d"), ('x", "y', "p q"), ("line\nbreak", "ü")])
def test_awkward_component_names_survive_csv_compare_and_api(
        tmp_path: Path, types_fmu: Path, names: tuple[str, str]) -> None:
    src, dst = names
    attr = {'"': "&quot;", "\n": "&#10;"}
    quoted = tuple("".join(attr.get(ch, ch) for ch in name) for name in names)
    folder = tmp_path / "sys"
    system(folder, types_fmu, names=quoted,
           connections=[connection(f"{quoted[0]}.y_Real", f"{quoted[1]}.u_Real")])
    out = tmp_path / "out.csv"
    result = orchestrator.simulate(folder, output=out, parameters={f"{src}.p_Real": 4.0})
    assert list(result[f"{dst}.e_Real"]) == [4.0] * 4
    with out.open(newline="", encoding="utf-8") as handle:
        header = next(csv.reader(handle))
    assert header[:3] == ["time", f"{src}.y_Real", f"{src}.e_Real"]
    assert f"{dst}.e_String" in header and len(header) == 1 + 2 * 14
    table = read_table(out)
    assert table.column(f"{dst}.e_Real").tolist() == [4.0] * 4
    assert compare(out, result).passed and compare(result, out).passed


# -- --plot is checked before the run -------------------------------------------------------

@pytest.mark.parametrize("plot, message", [
    ("figure.xyz", "cannot write '.xyz' files"),
    ("figure", "cannot write 'no extension' files"),
    ("file.txt/figure.png", "is not a folder"),
    ("folder.png", "is a folder"),
])
def test_plot_path_is_refused_before_the_run(tmp_path: Path, types_fmu: Path, plot: str,
                                             message: str,
                                             capsys: pytest.CaptureFixture) -> None:
    folder = system(tmp_path / "sys", types_fmu)
    (tmp_path / "file.txt").write_text("")
    (tmp_path / "folder.png").mkdir()
    out = tmp_path / "out.csv"
    assert main([str(folder), "-o", str(out), "-q", "--plot", str(tmp_path / plot)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not out.exists() and not out.with_suffix(".run.json").exists()  # nothing ran


def test_compare_plot_path_is_refused_with_one_line(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture) -> None:
    path = tmp_path / "r.csv"
    path.write_text('"time","x"\n0,1\n1,2\n')
    assert main(["compare", str(path), str(path), "--plot", str(tmp_path / "p.xyz")]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "cannot write '.xyz' files" in err[0]
    assert "PASS" not in captured.out  # refused before comparing, not after the report


def test_single_instance_fmu_is_recognized_in_two_copies(tmp_path: Path,
                                                         single_instance_fmu: Path) -> None:
    """The same FMU (same GUID) under two file names is still one FMU."""
    folder = tmp_path / "sys"
    (folder / "resources").mkdir(parents=True)
    shutil.copy(single_instance_fmu, folder / "resources" / "CoTypes.fmu")
    shutil.copy(single_instance_fmu, folder / "resources" / "Copy.fmu")
    write_ssd(folder, [component("a", "CoTypes"), component("b", "Copy")], [], stop_time=0.3)
    with pytest.raises(SystemCheckError, match="components 'a', 'b' all instantiate FMU "
                                               "'CoTypes.fmu'"):
        check(folder)
