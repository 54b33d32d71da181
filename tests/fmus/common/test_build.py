"""The FMU builder: reproducible archives, GUIDs that follow the interface, clean imports,
and every built FMU valid (fmpy's validate_fmu: FMI 2.0 XSD, ModelStructure, units)."""

from __future__ import annotations

import ast
import shutil
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from fmus.build import COMMON_MODULES, FMU_SOURCES, FmuSource, build_all, build_fmu
from tests.support.fmu_harness import BUILT, rewritten_fmu

pytestmark = pytest.mark.integration

ALLOWED = {"pythonfmu", "conforming_slave", "conforming_description", "conforming_slave_state"}


@pytest.mark.parametrize("name", list(FMU_SOURCES))
def test_built_fmu_is_valid_with_units_everywhere(fmu_dir: Path, name: str) -> None:
    fmu = fmu_dir / f"{name}.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu), validate=True)
    assert md.fmiVersion == "2.0" and md.coSimulation is not None
    assert md.unitDefinitions, "UnitDefinitions missing"
    assert md.guid.startswith("{") and md.generationDateAndTime is None
    declared = {u.variable.name for u in md.outputs}
    assert declared == {v.name for v in md.modelVariables if v.causality == "output"}
    assert all(u.dependencies is not None for u in md.outputs), "dependencies must be explicit"


# FMI 2.0 XSD: the children of fmiModelDescription, in this order, each at most once.
FMI2_SEQUENCE = ("ModelExchange", "CoSimulation", "UnitDefinitions", "TypeDefinitions",
                 "LogCategories", "DefaultExperiment", "VendorAnnotations", "ModelVariables",
                 "ModelStructure")


def _model_description(fmu: Path) -> ElementTree.Element:
    with zipfile.ZipFile(fmu) as archive:
        return ElementTree.fromstring(archive.read("modelDescription.xml"))


@pytest.mark.parametrize("name", BUILT)
def test_model_description_elements_follow_the_fmi2_order(fmu_dir: Path, name: str) -> None:
    root = _model_description(fmu_dir / f"{name}.fmu")
    tags = [child.tag for child in root]
    assert tags == [tag for tag in FMI2_SEQUENCE if tag in tags]
    tools = [tool.get("name") for tool in root.iterfind("VendorAnnotations/Tool")]
    assert len(tools) == len(set(tools)), "a Tool name must be unique"
    for tool in root.iterfind("VendorAnnotations/Tool"):
        assert len(tool) <= 1, "the schema allows one element inside a Tool"


@pytest.fixture(scope="module")
def summary_fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small FMU with two run-summary outputs (independent of the arm2 models)."""
    folder = tmp_path_factory.mktemp("summary_src")
    (folder / "CoSummary.py").write_text(
        "from conforming_slave import ConformingSlave\n\n\n"
        "class CoSummary(ConformingSlave):\n"
        "    def __init__(self, **kwargs):\n"
        "        super().__init__(**kwargs)\n"
        "        self.u = 0.0\n"
        "        self.declare('u', 'input', unit='V')\n"
        "        self.declare('peak', 'output', unit='V', depends_on=('u',),\n"
        "                     getter=lambda: abs(self.u), summary='max', summary_label='peak')\n"
        "        self.declare('last', 'output', unit='V', depends_on=('u',),\n"
        "                     getter=lambda: self.u, summary='final')\n\n"
        "    def do_step(self, current_time, step_size):\n"
        "        return True\n")
    return build_fmu(FmuSource("CoSummary", folder, ()), tmp_path_factory.mktemp("summary"))


def test_summary_annotation_is_valid_and_placed_before_the_variables(summary_fmu: Path,
                                                                      tmp_path: Path) -> None:
    assert validate_fmu(str(summary_fmu)) == []
    root = _model_description(summary_fmu)
    tags = [child.tag for child in root]
    assert tags.index("VendorAnnotations") == tags.index("ModelVariables") - 1
    (tool,) = root.findall("VendorAnnotations/Tool")
    assert tool.get("name") == "org.arm2-cosim.summary"
    (wrapper,) = list(tool)
    assert wrapper.tag == "Summaries"
    assert [dict(s.attrib) for s in wrapper] == [
        {"variable": "peak", "reduce": "max", "label": "peak"},
        {"variable": "last", "reduce": "final", "label": "last"}]

    # The validator really checks both rules: the block after ModelVariables, or the
    # entries directly inside the Tool (more than one element), are errors.
    def move_after_variables(root: ElementTree.Element) -> None:
        block = root.find("VendorAnnotations")
        root.remove(block)
        root.append(block)

    def without_wrapper(root: ElementTree.Element) -> None:
        tool = root.find("VendorAnnotations/Tool")
        wrapper = tool[0]
        tool.remove(wrapper)
        tool.extend(list(wrapper))

    for edit in (move_after_variables, without_wrapper):
        problems = validate_fmu(str(rewritten_fmu(summary_fmu, tmp_path / f"{edit.__name__}.fmu",
                                               edit)))
        assert len(problems) == 1 and "is not expected" in problems[0], problems


def test_builds_are_byte_identical(tmp_path: Path, fmu_dir: Path) -> None:
    again = build_all(tmp_path)
    for path in again:
        assert path.read_bytes() == (fmu_dir / path.name).read_bytes(), path.name


def test_guid_changes_with_the_interface(tmp_path: Path) -> None:
    source_dir = Path(__file__).parents[2] / "support" / "fmus"
    copy = tmp_path / "src"
    copy.mkdir()
    shutil.copy(source_dir / "CoGain.py", copy / "CoGain.py")
    first = read_model_description(str(build_fmu(FmuSource("CoGain", copy, ()),
                                                 tmp_path / "a"))).guid
    same = read_model_description(str(build_fmu(FmuSource("CoGain", copy, ()),
                                                tmp_path / "b"))).guid
    text = (copy / "CoGain.py").read_text().replace(
        'self.declare("k", "parameter")',
        'self.declare("k", "parameter")\n        self.offset = 0.0\n'
        '        self.declare("offset", "parameter")')
    (copy / "CoGain.py").write_text(text)
    changed = read_model_description(str(build_fmu(FmuSource("CoGain", copy, ()),
                                                   tmp_path / "c"))).guid
    assert first == same and changed != first


@pytest.mark.parametrize("key", list(FMU_SOURCES))
def test_archive_layout(fmu_dir: Path, key: str) -> None:
    source = FMU_SOURCES[key]
    name = source.model_identifier
    with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as archive:
        names = set(archive.namelist())
        dates = {info.date_time for info in archive.infolist()}
        assert archive.read("resources/slavemodule.txt") == name.encode()
    assert {"modelDescription.xml", f"resources/{name}.py", "resources/conforming_slave.py",
            "resources/conforming_description.py", "resources/conforming_slave_state.py",
            "resources/slavemodule.txt", f"binaries/linux64/{name}.so",
            "documentation/readme.md"} <= names
    assert {f"resources/{module}.py" for module in source.modules} <= names
    assert any(n.startswith("resources/pythonfmu/") for n in names)
    assert len(dates) == 1, "zip entry times must be fixed"


@pytest.mark.parametrize("name", list(FMU_SOURCES))
def test_fmu_runtime_imports_only_standard_library(name: str) -> None:
    source = FMU_SOURCES[name]
    own = {m for m in source.modules} | {name}
    for path in [source.script, *(source.folder / f"{m}.py" for m in source.modules),
                 *COMMON_MODULES]:
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                modules = [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                modules = [node.module.split(".")[0]]
            else:
                continue
            for module in modules:
                assert (module in sys.stdlib_module_names or module in ALLOWED
                        or module in own), f"{path.name} imports {module}"


def test_arm2_archive_is_reproducible_and_valid(arm2_ssp: Path, tmp_path: Path) -> None:
    from arm2.build import build_ssp
    from orchestrator.run import check

    again = build_ssp(tmp_path / "arm2.ssp")
    assert again.read_bytes() == arm2_ssp.read_bytes()
    system = check(arm2_ssp)
    assert set(system.components) == {"planner", "rotation", "stretch", "lateral",
                                      "vertical", "body"}
    # 32 + 19 derivative signals (second order) + 4 normal forces (friction) + the
    # rotation's load inertia and its rate
    assert len(system.connections) == 57
    # every parameter of every component that the physical set names is bound
    bound = {(a.component, a.variable) for a in system.assignments}
    for joint in ("rotation", "stretch", "lateral", "vertical"):
        # q0 is not bound: each drive starts at the planner's first via point.
        for name in ("P", "Q", "K_M", "K_a", "R", "L", "k", "U_max", "mode",
                     "bandwidth", "control_period"):
            assert (joint, name) in bound
    assert ("planner", "via_times") in bound and ("body", "slope_deg") in bound


def test_archive_is_built_when_missing(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    import dataclasses
    import os

    from arm2.build import PRODUCT, SSP_SOURCES
    from orchestrator import artifacts
    from orchestrator.errors import UsageError

    archive = tmp_path / "arm2.ssp"
    product = dataclasses.replace(PRODUCT, archive=archive)
    monkeypatch.setattr(artifacts, "registered_products", lambda: {"arm2": product})
    assert artifacts.ensure_built(archive) == archive  # missing: built
    assert artifacts.ensure_built(archive) is None  # fresh: left alone
    os.utime(archive, (0, 0))  # file times do not matter, the sources' content does
    assert artifacts.ensure_built(archive) is None
    assert artifacts.ensure_built(tmp_path / "other.ssp") is None  # not ours: untouched
    with pytest.raises(UsageError, match="holds the sources"):
        artifacts.ensure_built(SSP_SOURCES)


def test_a_kept_model_description_is_reused_only_for_identical_sources(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The description cache of the mutation runner (fmus.build.DESCRIPTION_CACHE)."""
    from fmus import build as fmu_build
    from fmus.build import DESCRIPTION_CACHE, FmuSource
    from tests.support.ssp_helpers import TEST_FMUS

    source_dir = tmp_path / "src"
    shutil.copytree(TEST_FMUS, source_dir)
    cache = tmp_path / "cache"
    monkeypatch.setenv(DESCRIPTION_CACHE, str(cache))
    calls: list[str] = []
    describe = fmu_build._describe
    monkeypatch.setattr(fmu_build, "_describe",
                        lambda source: calls.append(source.model_identifier) or describe(source))
    first = fmu_build.build_fmu(FmuSource("CoGain", source_dir, ()), tmp_path / "a")
    again = fmu_build.build_fmu(FmuSource("CoGain", source_dir, ()), tmp_path / "b")
    assert calls == ["CoGain"] and first.read_bytes() == again.read_bytes()
    assert len(list(cache.glob("*.xml"))) == 1
    script = source_dir / "CoGain.py"
    script.write_text(script.read_text() + "\n# changed\n")
    fmu_build.build_fmu(FmuSource("CoGain", source_dir, ()), tmp_path / "c")
    assert calls == ["CoGain", "CoGain"] and len(list(cache.glob("*.xml"))) == 2
    monkeypatch.delenv(DESCRIPTION_CACHE)
    fmu_build.build_fmu(FmuSource("CoGain", source_dir, ()), tmp_path / "d")
    assert calls == ["CoGain"] * 3  # unset: never cached
