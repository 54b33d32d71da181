"""The documentation says what the code does: figures recomputed from runs, commands
run, and no document relies on one outside the repository."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from orchestrator.check import read_table

REPO = Path(__file__).resolve().parents[2]
DOCS = sorted([REPO / "README.md", *(REPO / "docs").glob("*.md"),
               *(REPO / "fmus").glob("*/readme.md"), *(REPO / "ssp").glob("**/readme.md"),
               *(REPO / "arm2").glob("**/*.md")])
ORCHESTRATE = Path(sys.executable).with_name("orchestrate")

# A document of the repository must stand alone: no pointer to a specification,
# an issue tracker entry or a section of a document that is not in the repository.
OUTSIDE_REFERENCES = [
    (re.compile(r"\bSPEC\b"), "the project specification (SPEC)"),
    (re.compile(r"\bspec\b", re.IGNORECASE), "'the spec'"),
    (re.compile(r"project('s)? specification", re.IGNORECASE), "the project specification"),
    (re.compile(r"\bissues?\b", re.IGNORECASE), "an issue"),
    (re.compile(r"#\d+\b"), "an issue number"),
]


def _read(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def _flat(path: Path) -> str:
    """The text with every run of white space (line breaks too) as one space."""
    return " ".join(_read(path).split())


def test_the_documents_exist() -> None:
    names = {p.relative_to(REPO).as_posix() for p in DOCS}
    assert {"README.md", "docs/errata.md", "docs/parameters.md", "docs/benchmarks.md",
            "docs/third-party-tools.md", "ssp/reference/readme.md",
            "fmus/joint_motor/readme.md", "fmus/body_tilt/readme.md",
            "fmus/quintic_planner/readme.md", "arm2/readme.md"} <= names


@pytest.mark.parametrize("path", DOCS, ids=lambda p: p.relative_to(REPO).as_posix())
def test_no_reference_to_documents_outside_the_repository(path: Path) -> None:
    found = []
    for number, line in enumerate(_read(path).splitlines(), start=1):
        for pattern, what in OUTSIDE_REFERENCES:
            if pattern.search(line):
                found.append(f"{path.name}:{number}: {what}: {line.strip()[:90]}")
    assert not found, "\n".join(found)


def test_the_outside_reference_patterns_catch_what_they_should() -> None:
    for text in ("see SPEC §3", "SPEC.md", "the spec says", "as issue 7 asks", "issue #7",
                 "decided in the project specification", "the issue's bound"):
        assert any(p.search(text) for p, _ in OUTSIDE_REFERENCES), text
    for text in ("paper §4.1", "the drive's specification in readme.md", "E4", "§5 below"):
        assert not any(p.search(text) for p, _ in OUTSIDE_REFERENCES), text


def test_errata_are_documented_in_the_repository() -> None:
    text = _read(REPO / "docs" / "errata.md")
    for erratum in ("E1", "E2", "E3", "E4", "E5", "E6", "D1"):
        assert f"## {erratum} " in text
    assert "`paper`" in text and "`physical`" in text
    for path in (REPO / "README.md", REPO / "fmus" / "quintic_planner" / "readme.md",
                 REPO / "docs" / "parameters.md"):
        assert "docs/errata.md" in _read(path), path.name


def test_no_development_machine_paths_in_the_reference_readme() -> None:
    text = _read(REPO / "ssp" / "reference" / "readme.md")
    assert "/work/" not in text and "activate" not in text


# -- figures recomputed from a default run --------------------------------------------

@pytest.fixture(scope="module")
def default_run(arm2_ssp: Path, tmp_path_factory: pytest.TempPathFactory):
    """`orchestrate arm2.ssp` at its defaults (the session's freshly built archive)."""
    result = tmp_path_factory.mktemp("docs_run") / "arm2.csv"
    subprocess.run([str(ORCHESTRATE), str(arm2_ssp), "-q", "-o", str(result)], check=True,
                   capture_output=True, timeout=300)
    return read_table(result)


@pytest.mark.integration
def test_parameters_md_plausibility_figures(default_run) -> None:
    text = _flat(REPO / "docs" / "parameters.md")
    load = default_run.column("body.load.rotation")
    k = int(np.argmax(np.abs(load)))
    theta = default_run.column("rotation.q")[k]
    assert f"{load[k]:.2f} N·m at {default_run.time[k]:.3f} s" in text
    assert f"θ2 = {theta:.3f} rad ({np.degrees(theta):.1f}°" in text
    joints = ("rotation", "stretch", "lateral", "vertical")
    peaks = {j: default_run.column(f"{j}.peak_U")[-1] for j in joints}
    assert (f"peak armature voltages (`peak_U`, over every 1-ms servo sample) "
            f"{peaks['rotation']:.1f} V (rotation), "
            f"{peaks['stretch']:.1f} V (stretch), {peaks['lateral']:.1f} V (lateral), "
            f"{peaks['vertical']:.1f} V (vertical)") in text
    # Sampled at the communication points the voltage peaks are no larger.
    for j in joints:
        assert np.max(np.abs(default_run.column(f"{j}.U_applied"))) <= peaks[j]
    currents = {j: default_run.column(f"{j}.peak_i")[-1] for j in joints}
    assert (f"peak currents (`peak_i`) {currents['rotation']:.1f} A (rotation), "
            f"{currents['stretch']:.3f} A (stretch), {currents['lateral']:.3f} A (lateral), "
            f"{currents['vertical']:.3f} A (vertical)") in text
    energy = {name: default_run.column(f"rotation.{name}")[-1]
              for name in ("E_electrical", "E_copper", "E_mechanical")}
    assert (f"{energy['E_electrical']:.1f} J drawn, {energy['E_copper']:.1f} J of copper "
            f"loss, {energy['E_mechanical']:.2f} J of mechanical work") in text
    speed = max(np.max(np.abs(default_run.column(f"{j}.omega")))
                for j in ("stretch", "lateral", "vertical"))
    assert f"at most {speed:.1f} rad/s motor speed" in text
    assert f"{0.5 * speed:.1f} V of back-EMF" in text


@pytest.mark.integration
def test_benchmarks_md_states_todays_final_tilt(default_run) -> None:
    text = _flat(REPO / "docs" / "benchmarks.md")
    tilt = default_run.column("body.tilt")[-1]
    assert f"against the orchestrator's {tilt:.6f}°" in text
    # a figure from a run older than what it measures says so, not passing for current
    assert "predates a change to what it measures" in text and "not re-measured" in text


@pytest.mark.integration
@pytest.mark.slow
def test_benchmarks_md_fmpy_ssp_figures(arm2_ssp: Path, tmp_path: Path) -> None:
    """fmpy's simulate_ssp ignores the bindings; its final tilt is the one quoted."""
    import zipfile

    from fmpy.ssp.simulation import simulate_ssp

    text = _flat(REPO / "docs" / "benchmarks.md")
    result = simulate_ssp(str(arm2_ssp), stop_time=15.0, step_size=1e-3)
    assert f"fmpy.ssp ends at tilt {result['body.tilt'][-1]:.6f}°" in text
    changed = tmp_path / "slope20.ssp"
    with zipfile.ZipFile(arm2_ssp) as source, zipfile.ZipFile(changed, "w") as target:
        for info in source.infolist():
            data = source.read(info)
            if info.filename == "parameters/physical/body.ssv":
                data = data.replace(b'name="slope_deg"><ssv:Real value="10.0"',
                                    b'name="slope_deg"><ssv:Real value="20.0"')
                assert b'value="20.0"' in data
            target.writestr(info, data)
    start = simulate_ssp(str(changed), stop_time=0.01, step_size=1e-3)
    assert start["body.tilt"][0] == pytest.approx(10.0, abs=1e-6)  # measured 1.5e-7; 6.5x
    assert "`slope_deg` = 20 bound starts at 10°" in text


# -- the claims of the README and the usage guide ---------------------------------------

@pytest.mark.integration
def test_usage_exit_code_for_a_value_the_fmu_rejects(arm2_ssp: Path, tmp_path: Path) -> None:
    """The exit codes are written once, in docs/orchestrator.md; the usage guide points
    there with the example it states."""
    reference = _flat(REPO / "docs" / "orchestrator.md")
    assert "| 2 | invalid input or usage" in reference
    assert "Includes every value the FMU itself rejects while initializing" in reference
    assert "`--set rotation.P=0` exits 2 with the FMU's message" in _flat(
        REPO / "docs" / "usage.md")
    done = subprocess.run([str(ORCHESTRATE), str(arm2_ssp), "--set", "rotation.P=0", "-q",
                           "-o", str(tmp_path / "x.csv")], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2
    assert "invalid parameter: P" in done.stderr and "Traceback" not in done.stderr


@pytest.mark.integration
def test_usage_plot_draws_every_recorded_column(arm2_ssp: Path, tmp_path: Path) -> None:
    from orchestrator.observers import Recorder
    from orchestrator.plotting import plot_results
    from orchestrator.run import run_ssp
    from orchestrator.settings import RunSettings

    assert "`--plot FILE.png` draws every recorded column" in _flat(
        REPO / "docs" / "usage.md")
    recorder = Recorder()
    run_ssp(arm2_ssp, RunSettings(stop_time=0.01), [recorder])
    pages = plot_results(recorder, tmp_path / "plot.png")
    drawn = [line.get_label() for page in pages for axis in page.figure.axes
             for line in axis.get_lines() if line.get_gid() != "limit"]
    columns = [c for c in recorder.columns if c != "time"]
    assert "rotation.U_applied" in columns
    assert len(drawn) == len(columns)  # one line per column (panels per component)
    for column in columns:  # labelled with the variable name inside its component
        assert column.split(".", 1)[1] in drawn, column


def test_third_party_doc_units_are_what_the_fmus_declare(fmu_dir: Path) -> None:
    from fmpy import read_model_description

    text = _flat(REPO / "docs" / "third-party-tools.md")
    assert "all SI" not in text
    body = {v.name: v.unit for v in
            read_model_description(str(fmu_dir / "BodyTilt.fmu")).modelVariables}
    assert body["tilt"] == "deg" and body["slope_deg"] == "deg"
    assert "inclinometer output `tilt` (unit `deg`" in text


def test_ecos_set_name_in_the_docs_is_the_archives() -> None:
    import xml.etree.ElementTree as ET

    names = {ET.parse(p).getroot().get("name") for p in
             [REPO / "ssp/arm2/parameters/table1.ssv",
              *(REPO / "ssp/arm2/parameters/physical").glob("*.ssv")]}
    (name,) = names
    for path in (REPO / "README.md", REPO / "docs" / "third-party-tools.md",
                 REPO / "docs" / "parameters.md"):
        assert f'parameter_set="{name}"' in _flat(path), path.name


def test_ci_compares_the_main_job_with_the_reference() -> None:
    lines = [line.strip() for line in _read(REPO / ".ci" / "run").splitlines()
             if line.strip() and not line.lstrip().startswith("#")]
    run = lines.index(".venv/bin/orchestrate ssp/arm2.ssp -q -o .ci-results.csv")
    assert lines[run + 1] == (".venv/bin/orchestrate compare .ci-results.csv "
                              "ssp/reference/arm2_ref.csv")


def test_docs_state_the_ssds_default_step() -> None:
    """The communication step the SSD declares (the OSP annotation both libcosim and
    orchestrate read) is the one the third-party guide and the README's summary state."""
    ssd = (REPO / "ssp" / "arm2" / "SystemStructure.ssd").read_text(encoding="utf-8")
    steps = re.findall(r'baseStepSize="([^"]+)"', ssd)
    assert len(steps) == 1
    step = steps[0]
    assert f'baseStepSize="{step}"' in _flat(REPO / "docs" / "third-party-tools.md")
    assert f"step {float(step):g} s (SSD annotation" in _flat(REPO / "README.md")
