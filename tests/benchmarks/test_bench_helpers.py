"""The helpers of the benchmark scripts that decide what a figure measures: the cases of
``bench_sweep``, the archive ``bench_peers`` runs with a parameter set, and the model
modules ``bench_fmus --host-time`` counts in. The timings themselves are run on demand
(docs/benchmarks.md), never here."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from benchmarks import bench_fmus, bench_peers, bench_sweep

REPO = Path(__file__).resolve().parents[2]


def test_sweep_cases_vary_the_shipped_inertia_by_ten_percent() -> None:
    # The cases are the main job with another motor: ±10 % around the archive's P
    # (they once kept 9–11 kg·m², 20 000 times the shipped motor's 5e-4 kg·m²).
    shipped = bench_sweep.shipped_inertia()
    text = (REPO / "ssp/arm2/parameters/physical/rotation.ssv").read_text()
    assert f'name="P"><ssv:Real value="{shipped!r}"' in text
    values = bench_sweep.inertias(5)
    assert values[0] == pytest.approx(0.9 * shipped, rel=1e-12)
    assert values[2] == pytest.approx(shipped, rel=1e-12)
    assert values[-1] == pytest.approx(1.1 * shipped, rel=1e-12)
    assert values == sorted(set(values))
    assert bench_sweep.inertias(1, 2.0) == [1.8]


def test_shipped_inertia_names_a_file_without_p(tmp_path: Path) -> None:
    empty = tmp_path / "rotation.ssv"
    empty.write_text('<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/'
                     'SystemStructureParameterValues" version="1.0" name="x">'
                     '<ssv:Parameters/></ssv:ParameterSet>')
    with pytest.raises(SystemExit, match="rotation.ssv sets no P"):
        bench_sweep.shipped_inertia(empty)


@pytest.mark.integration
def test_a_folded_parameter_set_runs_as_the_parameter_set_option(
        arm2_ssp: Path, tmp_path: Path) -> None:
    folded = bench_peers.with_parameter_set(arm2_ssp, "realistic", tmp_path / "r.ssp")
    with zipfile.ZipFile(folded) as archive:
        rotation = archive.read("parameters/physical/rotation.ssv").decode()
    assert 'name="encoder_resolution"' in rotation and 'name="noise_seed"' in rotation
    assert rotation.count('name="alpha_R"') == 1  # replaced, not duplicated
    orchestrate = Path(sys.executable).with_name("orchestrate")
    common = ["--stop-time", "0.3", "-q"]
    subprocess.run([str(orchestrate), str(folded), *common, "-o", str(tmp_path / "a.csv")],
                   check=True, capture_output=True)
    subprocess.run([str(orchestrate), str(arm2_ssp), *common, "--parameter-set",
                    str(REPO / "ssp/arm2/parameters/realistic.ssv"),
                    "-o", str(tmp_path / "b.csv")], check=True, capture_output=True)
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_a_parameter_set_for_an_unknown_instance_is_refused(arm2_ssp: Path,
                                                            tmp_path: Path) -> None:
    with zipfile.ZipFile(arm2_ssp) as source, \
            zipfile.ZipFile(tmp_path / "odd.ssp", "w") as target:
        for info in source.infolist():
            target.writestr(info, source.read(info))
        target.writestr("parameters/odd.ssv", (
            '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/'
            'SystemStructureParameterValues" version="1.0" name="odd"><ssv:Parameters>'
            '<ssv:Parameter name="gripper.k"><ssv:Real value="1"/></ssv:Parameter>'
            '</ssv:Parameters></ssv:ParameterSet>'))
    with pytest.raises(SystemExit, match="names instances the archive does not have: "
                                         "gripper"):
        bench_peers.with_parameter_set(tmp_path / "odd.ssp", "odd", tmp_path / "o.ssp")
    with pytest.raises(SystemExit, match="has no parameters/none.ssv"):
        bench_peers.with_parameter_set(arm2_ssp, "none", tmp_path / "n.ssp")


def test_host_time_counts_the_split_drive_modules(arm2_ssp: Path, tmp_path: Path) -> None:
    # In a fresh process, as the benchmark's children: the model's modules imported from
    # the archive's FMU (the model imports its siblings), the steppers' calls counted.
    script = (
        "import sys, json\n"
        "from pathlib import Path\n"
        "from benchmarks.bench_fmus import _count_model_calls\n"
        f"counts = _count_model_calls(Path({str(arm2_ssp)!r}), Path({str(tmp_path)!r}))\n"
        "import joint_motor_model as m, joint_motor_plant as p\n"
        "params = m.plant.MotorParameters(P=1e-3, Q=0.0, k=1.0, K_M=1.0, K_a=1.0, R=1.0,"
        " L=1e-3)\n"
        "p.hold_matrices(params, 1e-3)\n"
        "stepper = p.ExactStepper(params, p.SampleGrid(0.0, 1e-3), None)\n"
        "stepper.matrices(1e-3)\n"
        "print(json.dumps([counts, m.plant is p]))\n")
    done = subprocess.run([sys.executable, "-c", script], cwd=REPO, capture_output=True,
                          text=True, check=True)
    counts, shared = __import__("json").loads(done.stdout.strip().splitlines()[-1])
    assert shared
    assert counts == {"exponentials": 1, "closed_forms": 1}
    assert (tmp_path / "joint_motor_plant.py").exists()


def test_the_pydll_level_takes_the_same_functions_from_the_loaded_library(
        arm2_ssp: Path, tmp_path: Path) -> None:
    # Table (e): the PyDLL pointers are the library's own functions with fmpy's
    # signatures, and they step the instance like fmpy's CDLL pointers.
    with zipfile.ZipFile(arm2_ssp) as archive:
        (tmp_path / "p.fmu").write_bytes(archive.read("resources/QuinticPlanner.fmu"))
    model = bench_fmus.Model(tmp_path / "p.fmu", tmp_path / "unzipped")
    fmu = bench_fmus.open_instance(model, {})
    try:
        kept = bench_fmus.ctypes_functions(fmu, "pydll")
        released = bench_fmus.ctypes_functions(fmu, "pointer")
        for pydll, cdll in zip(kept, released):
            assert pydll is not cdll and pydll.argtypes == cdll.argtypes
            assert pydll.restype == cdll.restype
        assert kept[0](fmu.component, 0.0, 1e-3, 1) == 0  # fmi2OK
    finally:
        bench_fmus.close_instance(fmu)


def test_fmu_calls_are_counted_once_through_an_override() -> None:
    # The arm2 FMUs override get_real/set_real (ConformingSlave): wrapping pythonfmu's
    # Fmi2Slave alone counted none of their reads; an override that calls its base is
    # one call, and a class defined inside the block is counted too.
    from pythonfmu.fmi2slave import Fmi2Slave

    from benchmarks.bench_orchestrator import counted_fmu_calls

    class Before(Fmi2Slave):
        def get_real(self, vrs):  # type: ignore[no-untyped-def]
            return super().get_real(vrs)

        def do_step(self, current_time, step_size):  # type: ignore[no-untyped-def]
            return True

    with counted_fmu_calls() as counts:
        class During(Before):
            def set_real(self, vrs, values):  # type: ignore[no-untyped-def]
                return None

        slave = object.__new__(During)
        assert slave.get_real([]) == []
        slave.set_real([1, 2], [0.0, 0.0])
    assert counts["get_real"] == [1, 0]
    assert counts["set_real"] == [1, 2]
    assert "counting" not in repr(Before.get_real) and "counting" not in repr(
        During.set_real)  # restored


@pytest.mark.integration
def test_orchestrate_reads_every_component_each_step(arm2_ssp: Path) -> None:
    from benchmarks.bench_orchestrator import calls_per_step

    per_step = calls_per_step(arm2_ssp, ["orchestrate"])["orchestrate"]
    # Six components read (the settle pass again), five of them written.
    assert per_step["get_real calls"] >= 6 and per_step["set_real calls"] >= 5
    assert per_step["get_real values"] > per_step["get_real calls"]


def _with_set(arm2_ssp: Path, out: Path, parameters: str, ssd_edit=None) -> Path:  # noqa: ANN001
    """A copy of ``arm2_ssp`` with ``parameters/extra.ssv`` holding ``parameters`` (and
    its SSD passed through ``ssd_edit``)."""
    with zipfile.ZipFile(arm2_ssp) as source, zipfile.ZipFile(out, "w") as target:
        for info in source.infolist():
            data = source.read(info)
            if info.filename == "SystemStructure.ssd" and ssd_edit is not None:
                data = ssd_edit(data.decode()).encode()
            target.writestr(info, data)
        target.writestr("parameters/extra.ssv", (
            '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/'
            'SystemStructureParameterValues" version="1.0" name="extra"><ssv:Parameters>'
            f'{parameters}</ssv:Parameters></ssv:ParameterSet>'))
    return out


def test_a_folded_name_keeps_the_dots_after_the_instance(arm2_ssp: Path,
                                                         tmp_path: Path) -> None:
    archive = _with_set(arm2_ssp, tmp_path / "dots.ssp",
                        '<ssv:Parameter name="planner.rotation.test_value">'
                        '<ssv:Real value="2.5"/></ssv:Parameter>')
    folded = bench_peers.with_parameter_set(archive, "extra", tmp_path / "f.ssp")
    with zipfile.ZipFile(folded) as result:
        planner = result.read("parameters/table1.ssv").decode()
    assert 'name="rotation.test_value"' in planner


def test_a_set_for_a_component_that_binds_no_file_is_refused(arm2_ssp: Path,
                                                              tmp_path: Path) -> None:
    def unbind_body(text: str) -> str:
        binding = '<ssd:ParameterBinding source="parameters/physical/body.ssv"/>'
        assert binding in text
        return text.replace(binding, "")

    archive = _with_set(arm2_ssp, tmp_path / "unbound.ssp",
                        '<ssv:Parameter name="body.g"><ssv:Real value="9.8"/></ssv:Parameter>',
                        unbind_body)
    with pytest.raises(SystemExit, match="component body binds no parameter file"):
        bench_peers.with_parameter_set(archive, "extra", tmp_path / "f.ssp")
