"""``orchestrate export``: the arm2 system as one FMI 2.0 co-simulation FMU.

The exported FMU must agree with ``orchestrate`` itself (the reference of every check
here is a run of the same archive by the master, never data the exporter made), pass
fmpy's validation, and run in third-party hosts that hold nothing of this repository:
fmpy's command line and libcosim in a ``python -I -S`` whose ``sys.path`` is the
standard library plus links to the host's own distributions (their declared
requirements, resolved from the installed metadata), and Ecos in the virtual
environment of benchmarks/hosts.py (``$ECOS_PYTHON``, else made once in
``$ARM2_HOSTS_DIR`` or build/hosts/; slow:
``python -m pytest tests/orchestrator/export/test_export.py -m slow``). The host programs are
those of benchmarks/hosts.py.

``python -m tests.orchestrator.export.test_export [H ...]`` prints the deviation of each host from
``orchestrate`` at host steps ``H`` (default 0.01 s, the archive's step): the table of
docs/export.md.
"""

from __future__ import annotations

import csv
import ctypes
import importlib.metadata
import json
import math
import os
import shutil
import subprocess
import sys
import zipfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from benchmarks import hosts
from orchestrator.cli import main
from orchestrator.export import export_fmu
from orchestrator.export import runtime as container_runtime
from orchestrator.settings import RunSettings

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[3]
CHECKED = ("body.tilt", "body.tilt_cross")
H = 0.01  # the archive's communication step [s]
BANNED = ("orchestrator", "arm2", "fmus", "tests", "pythonfmu")

#: Run by ``python -I -S``: put the host's site on sys.path, prove that nothing of this
#: repository (and no pythonfmu) can be imported, then run the host script.
BOOT = """
import importlib.util, sys
site, script = sys.argv[1], sys.argv[2]
sys.path.append(site)
for name in BANNED:
    if importlib.util.find_spec(name) is not None:
        raise SystemExit(f"not isolated: {name} is importable")
sys.argv = [script, *sys.argv[3:]]
exec(compile(open(script).read(), script, "exec"), {"__name__": "__main__"})
""".replace("BANNED", repr(BANNED))

#: The host programs (fmpy's command line, libcosim, Ecos; argv FMU H STOP OUT NAME...)
#: are those of benchmarks/hosts.py, which runs them on the archive too.
FMPY_HOST, LIBCOSIM_HOST, ECOS_HOST = hosts.FMPY_SIMULATE, hosts.LIBCOSIM, hosts.ECOS


# -- helpers ------------------------------------------------------------------------------

def read_columns(path: Path) -> dict[str, np.ndarray]:
    """A result CSV as float columns by name (True/False as 1/0)."""
    with open(path, newline="") as stream:
        rows = list(csv.reader(stream))
    header = [name.strip('"') for name in rows[0]]

    def number(text: str) -> float:
        lowered = text.strip().lower()
        return float(lowered == "true") if lowered in ("true", "false") else float(text)

    return {name: np.array([number(row[k]) for row in rows[1:]])
            for k, name in enumerate(header)}


def host_site(folder: Path, distributions: Sequence[str]) -> Path:
    """A folder of links to the top-level packages of ``distributions`` and of every
    requirement they declare (no extras), as installed in this environment."""
    from packaging.requirements import Requirement

    folder.mkdir(parents=True, exist_ok=True)
    seen: set[str] = set()
    todo = list(distributions)
    while todo:
        name = todo.pop().lower().replace("_", "-")
        if name in seen:
            continue
        seen.add(name)
        dist = importlib.metadata.distribution(name)
        for text in dist.requires or []:
            requirement = Requirement(text)
            if requirement.marker is None or requirement.marker.evaluate({"extra": ""}):
                todo.append(requirement.name)
        for top in sorted({f.parts[0] for f in dist.files or []} - {"..", "__pycache__"}):
            source = Path(str(dist.locate_file(top)))
            if source.exists() and not (folder / top).exists():
                (folder / top).symlink_to(source)
    return folder


def run_isolated(site: Path, host: str, args: Sequence[str], cwd: Path,
                 timeout: float = 300) -> subprocess.CompletedProcess[str]:
    """``host`` (a script's text) in ``python -I -S`` with only ``site`` added."""
    script = cwd / "host.py"
    script.write_text(host)
    boot = cwd / "boot.py"
    boot.write_text(BOOT)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    return subprocess.run([sys.executable, "-I", "-S", str(boot), str(site), str(script),
                           *args], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


def deviations(result: dict[str, np.ndarray], reference: dict[str, np.ndarray],
               names: Sequence[str] = CHECKED) -> dict[str, float]:
    """Largest |result - reference| per column at the result's times, which must all be
    reference times (to 1 ns)."""
    index = np.searchsorted(reference["time"], result["time"] - 5e-10)
    assert np.all(index < len(reference["time"]))
    assert np.allclose(reference["time"][index], result["time"], rtol=0, atol=1e-9)
    return {name: float(np.max(np.abs(result[name] - reference[name][index])))
            for name in names}


def orchestrate_reference(ssp: Path, stop: float = 15.0, **options: object
                          ) -> dict[str, np.ndarray]:
    from orchestrator import simulate

    result = simulate(ssp, stop_time=stop, variables=list(CHECKED), **options)
    assert result.status == "completed"
    return {"time": result.time, **{name: result[name] for name in CHECKED}}


# -- fixtures ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def exported(arm2_ssp: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return export_fmu(arm2_ssp, tmp_path_factory.mktemp("export") / "arm2.fmu").path


@pytest.fixture(scope="module")
def reference(arm2_ssp: Path) -> dict[str, np.ndarray]:
    """``orchestrate`` on the archive: the full 15 s at the archive's 10 ms."""
    return orchestrate_reference(arm2_ssp)


@pytest.fixture(scope="module")
def fmpy_site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return host_site(tmp_path_factory.mktemp("fmpy-host") / "site", ["fmpy"])


# -- the FMU itself ---------------------------------------------------------------------

def test_exported_fmu_passes_fmpy_validation(exported: Path) -> None:
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(exported)) == []


def test_variables_are_every_output_with_its_unit_and_the_bound_parameters(
        exported: Path, arm2_ssp: Path) -> None:
    from fmpy import read_model_description

    from orchestrator.run import check

    system = check(arm2_ssp)
    md = read_model_description(str(exported))
    variables = {v.name: v for v in md.modelVariables}
    outputs = [f"{c}.{v}" for c, v in system.columns()]
    assert [v.name for v in md.modelVariables if v.causality == "output"] == [
        *outputs, "next_event_time"]
    for name in outputs:
        owner, var_name = name.split(".", 1)
        source = system.components[owner].variables[var_name]
        assert variables[name].type == source.type
        if source.type == "Real":
            assert variables[name].unit == (source.unit or (
                source.declaredType.unit if source.declaredType else None))
    assert variables["body.tilt"].unit == "deg"
    deg = next(u for u in md.unitDefinitions if u.name == "deg")
    assert deg.baseUnit.rad == 1 and math.isclose(deg.baseUnit.factor, math.pi / 180)
    parameters = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    bound = {f"{a.component}.{a.variable}": a.value for a in system.assignments}
    assert set(parameters) == {n for n in bound if variables[n].causality == "parameter"}
    for name, var in parameters.items():
        value = bound[name]
        start = var.start
        if var.type == "Real":
            assert float(start) == value
        elif var.type != "String":
            assert str(start).lower() == str(value).lower()
    assert md.coSimulation.canHandleVariableCommunicationStepSize
    assert float(md.defaultExperiment.stepSize) == H


def test_runtime_imports_only_the_standard_library_and_pythonfmu(exported: Path) -> None:
    import ast

    with zipfile.ZipFile(exported) as archive:
        module = archive.read("resources/slavemodule.txt").decode()
        # the runtime and its companion, the FMI binding (runtime.py imports it by name)
        sources = [archive.read(f"resources/{module}{suffix}.py").decode()
                   for suffix in ("", "_fmi")]
        names = archive.namelist()
    assert any(n.startswith("resources/pythonfmu/") for n in names)
    imported = set()
    for source in sources:
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, ast.Import):
                imported |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                imported.add(node.module.split(".")[0])
    assert imported - sys.stdlib_module_names == {"pythonfmu"}
    assert 'import_module(f"{__name__}_fmi")' in sources[0]


# -- agreement with orchestrate ----------------------------------------------------------

def test_fmpy_in_process_is_bit_identical_to_orchestrate(
        exported: Path, reference: dict[str, np.ndarray]) -> None:
    from fmpy import simulate_fmu

    result = simulate_fmu(str(exported), stop_time=15.0, output_interval=H,
                          output=list(CHECKED))
    assert len(result) == len(reference["time"]) == 1501
    found = deviations({n: result[n] for n in ("time", *CHECKED)}, reference)
    assert found == {name: 0.0 for name in CHECKED}


@pytest.mark.parametrize("host_step", [0.05, 0.015, 0.005])
def test_host_steps_other_than_the_system_step(exported: Path, arm2_ssp: Path,
                                               host_step: float) -> None:
    """The container steps on its own 10-ms grid inside a longer host step and lands on
    every host point: the same as ``orchestrate`` with those points as event times."""
    from fmpy import simulate_fmu

    stop = 1.5
    result = simulate_fmu(str(exported), stop_time=stop, output_interval=host_step,
                          output=list(CHECKED))
    points = [k * host_step for k in range(1, round(stop / host_step))]
    expected = orchestrate_reference(arm2_ssp, stop, event_times=points)
    found = deviations({n: result[n] for n in ("time", *CHECKED)}, expected)
    assert found == {name: 0.0 for name in CHECKED}
    if host_step == 0.05:  # on the grid: the plain run itself
        assert deviations({n: result[n] for n in ("time", *CHECKED)},
                          orchestrate_reference(arm2_ssp, stop)) == {n: 0.0 for n in CHECKED}


def test_a_parameter_set_in_initialization_mode_is_applied(exported: Path,
                                                           arm2_ssp: Path,
                                                           tmp_path: Path) -> None:
    """fmi2SetReal of a container parameter after fmi2EnterInitializationMode reaches the
    component (the first initialization pass is repeated), as ``--set`` would."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(exported))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(exported), str(tmp_path / "u")),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="system")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0, stopTime=1.0)
    fmu.enterInitializationMode()
    fmu.setReal([vrs["body.slope_deg"]], [14.0])
    fmu.exitInitializationMode()
    tilts = [fmu.getReal([vrs["body.tilt"]])[0]]
    for k in range(100):
        fmu.doStep(k * H, H)
        tilts.append(fmu.getReal([vrs["body.tilt"]])[0])
    fmu.terminate()
    fmu.freeInstance()
    expected = orchestrate_reference(arm2_ssp, 1.0, parameters={"body.slope_deg": 14.0})
    assert tilts == list(expected["body.tilt"])
    assert tilts[0] != 10.0  # the archive's own slope gives 10 deg at the start


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/maps")
def test_reset_repeats_the_run_and_free_unloads_the_components(exported: Path,
                                                               tmp_path: Path) -> None:
    """fmi2Reset starts the system anew; fmi2FreeInstance without fmi2Terminate frees
    every component instance and unloads their libraries (the slave holds no reference
    cycle, so pythonfmu's release of it is its end)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(exported))
    vr = next(v.valueReference for v in md.modelVariables if v.name == "body.tilt_cross")
    folder = str(extract(str(exported), str(tmp_path / "u")))

    def mapped() -> set[str]:
        with open("/proc/self/maps") as maps:
            return {Path(line.split()[-1]).name for line in maps if folder in line}

    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="system")
    fmu.instantiate()

    def run() -> list[float]:
        fmu.setupExperiment(startTime=0.0, stopTime=1.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        values = []
        for k in range(30):
            fmu.doStep(k * H, H)
            values.append(fmu.getReal([vr])[0])
        return values

    first = run()
    components = {f"{m.coSimulation.modelIdentifier}.so" for m in
                  (read_model_description(str(p)) for p in
                   Path(folder, "resources", "fmus").iterdir())}
    assert components <= mapped()
    fmu.reset()
    assert run() == first and any(first)
    fmu.freeInstance()
    assert not components & mapped()
    fmu.freeLibrary()


def test_chosen_parameters_only(arm2_ssp: Path, tmp_path: Path) -> None:
    from fmpy import read_model_description

    path = tmp_path / "one.fmu"
    assert main(["export", str(arm2_ssp), "-o", str(path), "--parameter", "body.slope_deg",
                 "--parameter", "planner.via_*"]) == 0
    md = read_model_description(str(path))
    assert sorted(v.name for v in md.modelVariables if v.causality == "parameter") == [
        "body.slope_deg", "planner.via_times"]


def test_every_type_unit_conversion_and_gauss_seidel(tmp_path: Path) -> None:
    """A generic system: connections of every FMI type, a unit conversion (degC -> K) and
    a LinearTransformation, Gauss-Seidel, an .ssd file as input; every output of the
    container equals ``orchestrate``'s, a String parameter set by the host included."""
    from fmpy import simulate_fmu

    from fmus.build import FmuSource, build_fmu
    from orchestrator import simulate
    from tests.support.ssp_helpers import TEST_FMUS, component, connection, inline_values, write_ssd

    folder = tmp_path / "sys"
    (folder / "resources").mkdir(parents=True)
    for name in ("CoTypes", "CoUnits"):
        build_fmu(FmuSource(name, TEST_FMUS, ()), folder / "resources")
    types = ("Real", "Integer", "Boolean", "String", "Enumeration")
    scale = ('<ssc:LinearTransformation factor="2.0" offset="0.5"/>')
    ssd = write_ssd(folder, [
        component("src", "CoTypes"), component("dst", "CoTypes"),
        component("hot", "CoUnits", bindings=inline_values({"p_degC": ("Real", "20", None),
                                                           "p_s": ("Real", "0.25", None)})),
        component("probe", "CoUnits")],
        [*(connection(f"src.y_{t}", f"dst.u_{t}") for t in types),
         connection("hot.y_degC", "probe.u_K"), connection("hot.y_s", "probe.u_ms", scale)],
        stop_time=0.5)
    ssd.write_text(ssd.read_text().replace(
        "</ssd:System>", '<ssd:Annotations><ssc:Annotation type="org.arm2-cosim.master">'
        '<m:Master xmlns:m="https://arm2-cosim.org/SSP/master" algorithm="gauss-seidel" '
        'stepSize="0.1"><m:EventTime value="0.27"/></m:Master></ssc:Annotation></ssd:Annotations>'
        "</ssd:System>"))
    fmu = tmp_path / "generic.fmu"
    assert main(["export", str(ssd), "-o", str(fmu), "--parameter", "src.p_*",
                 "--parameter", "hot.p_degC"]) == 0
    label = 'hé "x",y'
    # the host's 0.05-s points are extra points of the container's 0.1-s grid
    expected = simulate(ssd, parameters={"src.p_String": label},
                        event_times=[k * 0.05 for k in range(1, 10)])
    result = simulate_fmu(str(fmu), stop_time=0.5, output_interval=0.05,
                          start_values={"src.p_String": label})
    times = list(np.round(result["time"] * 1e9))
    shared = [k for k, t in enumerate(expected.time) if round(t * 1e9) in times]
    rows = [times.index(round(expected.time[k] * 1e9)) for k in shared]
    # 0, 0.05, ..., 0.5 and the event at 0.27 (inside a host step: the host sees no row)
    assert len(expected.time) == 12 and len(shared) == 11
    checked = 0
    for name in expected.columns:
        if name in result.dtype.names and name not in expected.text:
            assert list(result[name][rows].astype(float)) == list(expected[name][shared]), name
            checked += 1
    assert checked >= 40
    assert list(result["probe.e_K"][rows]) == [293.15] * len(rows)  # 20 degC
    # 0.25 s is 250 ms; the transformation acts in the end's unit after the conversion
    assert list(result["probe.e_ms"][rows]) == [2 * 250.0 + 0.5] * len(rows)
    # Strings (fmpy records none): through the FMI calls themselves
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu), str(tmp_path / "u")),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="s")
    slave.instantiate()
    slave.setString([vrs["src.p_String"]], [label])
    slave.setupExperiment(startTime=0.0, stopTime=0.5)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    slave.doStep(0.0, 0.3)  # three grid steps and the event at 0.27: four steps
    texts = [t.decode() for t in slave.getString([vrs["dst.e_String"], vrs["src.label"]])]
    slave.terminate()
    slave.freeInstance()
    assert texts == [label, 'step "4", ok'] and expected["dst.e_String"][-1] == label


# -- hosts that hold nothing of this repository -----------------------------------------------

def test_fmpy_command_line_in_an_isolated_interpreter(
        exported: Path, reference: dict[str, np.ndarray], fmpy_site: Path,
        tmp_path: Path) -> None:
    out = tmp_path / "fmpy.csv"
    done = run_isolated(fmpy_site, FMPY_HOST, [str(exported), str(H), "15", str(out),
                                               *CHECKED], tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    result = read_columns(out)
    assert len(result["time"]) == 1501
    assert deviations(result, reference) == {name: 0.0 for name in CHECKED}


def test_libcosim_runs_the_single_fmu_in_an_isolated_interpreter(
        exported: Path, reference: dict[str, np.ndarray], tmp_path: Path) -> None:
    pytest.importorskip("libcosimpy")
    site = host_site(tmp_path / "site", ["libcosimpy"])
    out = tmp_path / "libcosim.csv"
    done = run_isolated(site, LIBCOSIM_HOST, [str(exported), str(H), "15", str(out),
                                              *CHECKED], tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    result = read_columns(out)
    assert len(result["time"]) == 1501
    assert deviations(result, reference) == {name: 0.0 for name in CHECKED}


def ecos_python() -> Path:
    """A Python with ecospy 0.7.2: ``$ECOS_PYTHON``, else the hosts' virtual environment
    (benchmarks/hosts.py: in ``$ARM2_HOSTS_DIR``, default build/hosts/, made once)."""
    try:
        return hosts.env_python(hosts.ENVIRONMENTS["ecos"])
    except hosts.HostUnavailable as error:
        pytest.skip(f"cannot install ecospy: {error}")


@pytest.mark.slow
def test_ecos_runs_the_single_fmu(exported: Path, reference: dict[str, np.ndarray],
                                  tmp_path: Path) -> None:
    python = ecos_python()
    probe = subprocess.run([str(python), "-c", "import ecospy"], capture_output=True,
                           text=True)
    if probe.returncode != 0:
        pytest.skip(f"ecospy does not import (libtbb12 installed?): "
                    f"{probe.stderr.strip().splitlines()[-1:]}")
    script = tmp_path / "ecos_host.py"
    script.write_text(ECOS_HOST)
    out = tmp_path / "ecos.csv"
    done = subprocess.run([str(python), str(script), str(exported), str(H), "15", str(out),
                           *CHECKED], cwd=tmp_path, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    result = read_columns(out)
    assert len(result["time"]) == 1501
    assert deviations(result, reference) == {name: 0.0 for name in CHECKED}


# -- the coupling loop on its own ------------------------------------------------------

def _empty_coupling(step_ticks: int, events: Sequence[float] = ()) -> container_runtime.Coupling:
    config = {"fmus": [], "components": [], "order": [], "settle_order": [],
              "step_reads": [], "algorithm": "jacobi", "step_ticks": step_ticks,
              "start_time": 0.0, "connections": [], "event_sources": [],
              "finite_ranges": [], "parameters": [], "event_times": list(events)}
    coupling = container_runtime.Coupling(config, Path("."), lambda *_: None)
    coupling.start_up(0.0, 1.0)
    coupling.finish_initialization()
    return coupling


def test_sub_steps_land_on_grid_events_host_points_and_the_stop(monkeypatch) -> None:
    coupling = _empty_coupling(10_000_000, events=[0.033])
    steps: list[tuple[float, float]] = []
    monkeypatch.setattr(coupling, "_step", lambda t, h: steps.append((t, h)))
    announced = (ctypes.c_double * 1)(math.inf)
    coupling._event_sources = [(announced, 0)]
    coupling.advance(0.0, 0.025)  # two grid steps, then to the host's point
    coupling.advance(0.025, 0.025)  # the grid, the fixed event, the grid, the host point
    announced[0] = 0.0561  # announced at 0.05: lands inside the next host step
    coupling._collect_events(coupling.now)
    coupling.advance(0.05, 0.02)
    ends = [round(t + h, 9) for t, h in steps]
    assert ends == [0.01, 0.02, 0.025, 0.03, 0.033, 0.04, 0.05, 0.0561, 0.06, 0.07]
    assert coupling.next_event_seconds() == math.inf
    with pytest.raises(container_runtime.ContainerError, match="cannot step back"):
        coupling.advance(0.05, 0.01)
    coupling.advance(0.07 + 2e-12, 0.93)  # a host's accumulated time error is absorbed
    assert coupling.now == 1_000_000_000
    coupling.advance(1.0, 0.015)  # past the stop time: the grid, then the host point
    assert [round(t + h, 9) for t, h in steps[-2:]] == [1.01, 1.015]


def test_a_component_failure_is_one_message_naming_it(arm2_ssp: Path, tmp_path: Path) -> None:
    from fmpy import simulate_fmu
    from fmpy.fmi1 import FMICallException

    fmu = export_fmu(arm2_ssp, tmp_path / "bad.fmu",
                     settings=RunSettings(overrides=(("rotation.P", "0"),))).path
    messages: list[tuple[int, str]] = []
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode"):
        simulate_fmu(str(fmu), stop_time=0.1, output_interval=H, debug_logging=True,
                     logger=lambda _c, _i, status, _k, text: messages.append(
                         (status, text.decode())))
    assert (3, "component 'rotation' failed at t = 0 s: fmi2ExitInitializationMode "
               "returned fatal: [error] invalid parameter: P = 0.0 must be > 0") in messages
    # a literal % of a component's message survives the host's printf formatting
    assert any("2 % through" in text for _, text in messages), messages


# -- bad input -------------------------------------------------------------------------------

def test_bad_input_is_one_line_and_exit_2(arm2_ssp: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    readme = REPO / "README.md"
    cases = [
        (["export", str(readme), "-o", str(tmp_path / "a.fmu")], "neither an SSP"),
        (["export", str(arm2_ssp), "-o", str(tmp_path)], "is a folder"),
        (["export", str(arm2_ssp), "-o", str(tmp_path / "b.fmu"), "--parameter",
          "body.slope_dg"], "did you mean 'body.slope_deg'"),
        (["export", str(arm2_ssp), "-o", str(tmp_path / "c.fmu"), "--parameter",
          "body.tilt"], "not a parameter"),
        (["export", str(arm2_ssp), "-o", str(arm2_ssp)], "is an input"),
    ]
    for argv, expected in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert expected in err and err.count("\n") == 1 and "Traceback" not in err, err
    assert not list(tmp_path.glob("*.fmu"))


# -- the deviation table of docs/export.md -------------------------------------------------

def _common(result: dict[str, np.ndarray], reference: dict[str, np.ndarray]
            ) -> dict[str, float]:
    """Largest |result - reference| per checked column at the times both have."""
    ticks = np.round(reference["time"] * 1e9)
    keep = np.isin(np.round(result["time"] * 1e9), ticks)
    return deviations({n: v[keep] for n, v in result.items()}, reference)


def _measure(steps: Sequence[float]) -> None:  # pragma: no cover - a manual tool
    """Print, per host and host step, the deviation from ``orchestrate`` with the host's
    points as event times (``same points``) and from the plain run at 10 ms at the
    times both have (``plain``), and the host's wall time."""
    import tempfile
    import time

    from arm2.build import build_ssp

    work = Path(tempfile.mkdtemp(prefix="export_hosts_"))
    ssp = build_ssp(work / "arm2.ssp")
    fmu = export_fmu(ssp, work / "arm2.fmu").path
    sites = {"fmpy simulate": host_site(work / "fmpy-site", ["fmpy"]),
             "libcosim": host_site(work / "libcosim-site", ["libcosimpy"])}
    programs = {"fmpy simulate": FMPY_HOST, "libcosim": LIBCOSIM_HOST, "Ecos": ECOS_HOST}
    ecos = os.environ.get("ECOS_PYTHON")
    plain = orchestrate_reference(ssp)
    for h in steps:
        same = orchestrate_reference(ssp, event_times=[k * h for k in range(1, round(15 / h))])
        for name, host in programs.items():
            out = work / f"{name.split()[0]}-{h}.csv"
            args = [str(fmu), str(h), "15", str(out), *CHECKED]
            begin = time.perf_counter()
            if name == "Ecos":
                if not ecos:
                    continue
                script = work / "ecos_host.py"
                script.write_text(host)
                done = subprocess.run([ecos, str(script), *args], cwd=work,
                                      capture_output=True, text=True)
            else:
                done = run_isolated(sites[name], host, args, work)
            wall = time.perf_counter() - begin
            if done.returncode:
                print(name, h, "failed:", done.stderr[-500:])
                continue
            result = read_columns(out)
            print(json.dumps({"host": name, "step": h, "rows": len(result["time"]),
                              "same points": deviations(result, same),
                              "plain": _common(result, plain), "wall": round(wall, 2)}))
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":  # pragma: no cover
    _measure([float(a) for a in sys.argv[1:]] or [H])
