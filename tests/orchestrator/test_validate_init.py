"""`orchestrate validate` instantiates and initializes every FMU after the static checks
and lists every component that fails; a run reports the same failure as invalid input
(exit 2). No call reaches an instance after it returned fmi2Fatal."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator import slave as slave_module
from orchestrator.cli import main
from orchestrator.errors import InitializationError, SystemCheckError
from orchestrator.run import check
from orchestrator.settings import RunSettings
from tests.support.ssp_helpers import component, inline_parameters, write_ssd
from tests.support.summary_system import build_fmus, probe, system_folder, write_probe_system

pytestmark = pytest.mark.integration

LIMIT_MESSAGE = ("fmi2ExitInitializationMode returned fatal: [error] invalid parameter: "
                 "limit = -1.0 must be >= 0")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return build_fmus(tmp_path_factory.mktemp("validate_fmus"))


@pytest.fixture
def folder(tmp_path: Path, fmus: dict[str, Path]) -> Path:
    return system_folder(tmp_path, fmus)


@pytest.fixture
def instantiated(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The names of the components instantiated in the test, in order (the real
    ``FmuSlave.instantiate`` still runs)."""
    names: list[str] = []
    original = slave_module.FmuSlave.instantiate

    def spy(self, start: float, stop: float) -> None:
        names.append(self.name)
        original(self, start, stop)

    monkeypatch.setattr(slave_module.FmuSlave, "instantiate", spy)
    return names


def three_bad(folder: Path) -> Path:
    """Two instances of one FMU and one of another refuse their parameters; one is fine."""
    return write_probe_system(
        folder, probe("first", limit=-1.0), probe("fine", slope=2.0),
        probe("second", limit=-1.0),
        component("integrator", "CoIntegrator", bindings=inline_parameters({"fail_at": -1.0})))


def test_validate_lists_every_failing_component(folder: Path,
                                                capsys: pytest.CaptureFixture) -> None:
    three_bad(folder)
    assert main(["validate", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"{folder}: component 'first' failed to initialize: {LIMIT_MESSAGE}",
        f"{folder}: component 'second' failed to initialize: {LIMIT_MESSAGE}",
        f"{folder}: component 'integrator' failed to initialize: fmi2ExitInitializationMode "
        "returned fatal: [error] invalid parameter: fail_at = -1.0 must be >= 0",
        f"{folder}: 3 problem(s)"]


def test_check_initialize_raises_with_every_problem(folder: Path) -> None:
    three_bad(folder)
    with pytest.raises(InitializationError) as caught:
        check(folder, RunSettings(), initialize=True)
    assert caught.value.component == "first" and caught.value.exit_code == 2
    assert len(caught.value.problems) == 3
    assert str(caught.value).endswith("(and 2 more problems)")
    check(folder)  # the static checks alone pass


def test_validate_initializes_a_valid_system(folder: Path,
                                             capsys: pytest.CaptureFixture) -> None:
    write_probe_system(folder, probe(slope=2.0))
    assert main(["validate", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "valid: 1 components" in out and "every FMU initialized" in out


def test_validate_no_initialize_is_static_only(folder: Path,
                                               capsys: pytest.CaptureFixture) -> None:
    three_bad(folder)
    assert main(["validate", "--no-initialize", str(folder)]) == 0
    assert "every FMU initialized" not in capsys.readouterr().out


def test_validate_set_value_the_fmu_refuses(folder: Path,
                                            capsys: pytest.CaptureFixture) -> None:
    write_probe_system(folder, probe())
    assert main(["validate", str(folder), "--set", "probe.limit=-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == f"{folder}: component 'probe' failed to initialize: {LIMIT_MESSAGE}"


def test_validate_reports_a_non_finite_initial_output(folder: Path,
                                                      capsys: pytest.CaptureFixture) -> None:
    write_probe_system(folder, probe(nan_at=0.0))
    assert main(["validate", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"{folder}: component 'probe': output 'bad' is nan after initialization",
                   f"{folder}: 1 problem(s)"]


def test_static_problems_come_first_and_nothing_is_instantiated(
        folder: Path, instantiated: list[str]) -> None:
    write_probe_system(folder, probe(limit=-1.0))
    with pytest.raises(SystemCheckError):
        check(folder, RunSettings(overrides=(("probe.nothing", "1"),)), initialize=True)
    assert instantiated == []


def test_no_call_after_fatal(folder: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every call to an instance after it returned fmi2Fatal would be a defect: spy on the
    life-cycle and exchange calls and on close()."""
    three_bad(folder)
    calls: list[tuple[str, str]] = []
    closed: dict[str, bool] = {}
    for method in ("set_values", "get_values", "exit_initialization", "enter_initialization",
                   "set_start_values"):
        original = getattr(slave_module.FmuSlave, method)

        def spy(self, *args, _original=original, _method=method):
            assert not self.fatal, f"{_method} called on {self.name} after fmi2Fatal"
            calls.append((self.name, _method))
            return _original(self, *args)

        monkeypatch.setattr(slave_module.FmuSlave, method, spy)
    original_close = slave_module.FmuSlave.close

    libraries: dict[str, Path] = {}

    def close(self, abandon: bool = False) -> None:
        closed[self.name] = abandon or self.fatal
        libraries[self.name] = self.unzip_dir
        original_close(self, abandon)

    monkeypatch.setattr(slave_module.FmuSlave, "close", close)
    with pytest.raises(InitializationError):
        check(folder, RunSettings(), initialize=True)
    # each failing instance was abandoned; the fine one, on its own library, was freed
    assert closed == {"first": True, "fine": False, "second": True, "integrator": True}
    # "second" could be checked after "first" failed fatally only because each instance
    # loads its own copy of the FMU's library
    assert len(set(libraries.values())) == 4
    assert ("fine", "exit_initialization") in calls


def test_run_reports_initialization_failure_as_invalid_input(folder: Path, tmp_path: Path,
                                                             capsys: pytest.CaptureFixture
                                                             ) -> None:
    write_ssd(folder, [probe("probe", limit=-1.0)], [])
    code = main([str(folder), "-q", "-o", str(tmp_path / "r.csv")])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"orchestrate: error: component 'probe' failed to initialize: "
                   f"{LIMIT_MESSAGE}"]


def test_validate_prints_system_check_warnings(folder: Path,
                                               capsys: pytest.CaptureFixture) -> None:
    from tests.support.ssp_helpers import connection

    write_ssd(folder, [component("gain", "CoGain"), component("integrator", "CoIntegrator")],
              [connection("gain.y", "integrator.u")])
    assert main(["validate", str(folder)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith(f"{folder}: warning: SystemStructure.ssd:")
    assert "'gain.y' has unit 's' but 'integrator.u' has none" in out[0]
    assert "valid: 2 components" in out[1]


def test_values_out_of_range_and_an_fmu_refusal_are_listed_together(
        arm2_ssp: Path, capsys: pytest.CaptureFixture) -> None:
    """Values outside their declared min/max leave the structure sound: validate still
    initializes the other components and lists every problem in one report. The body
    and the rotation drive (with out-of-range values) get no call at all."""
    code = main(["validate", str(arm2_ssp), "--set", "body.K_body=-5",
                 "--set", "body.slope_deg=95", "--set", "rotation.mode=2",
                 "--set", "planner.via_times=0 1 5"])
    err = [line.removeprefix(f"{arm2_ssp}: ")
           for line in capsys.readouterr().err.strip().splitlines()]
    assert code == 2
    assert err == [
        "--set body.K_body=-5 -> body.K_body: value -5.0 N.m/rad is below the minimum "
        "0 N.m/rad",
        "--set body.slope_deg=95 -> body.slope_deg: value 95.0 deg is above the maximum "
        "90 deg",
        "--set rotation.mode=2 -> rotation.mode: value 2 is above the maximum 1",
        "component 'planner' failed to initialize: fmi2ExitInitializationMode returned "
        "fatal: [error] invalid parameter: rotation.via has 4 value(s) but via_times has 3",
        "4 problem(s)"]


def test_out_of_range_components_are_not_instantiated(
        arm2_ssp: Path, instantiated: list[str]) -> None:
    with pytest.raises(SystemCheckError) as caught:
        check(arm2_ssp, RunSettings(overrides=(("body.K_body", "-5"),)), initialize=True)
    assert len(caught.value.problems) == 1
    assert sorted(instantiated) == ["lateral", "planner", "rotation", "stretch", "vertical"]


def test_a_run_with_a_value_out_of_range_is_refused_before_any_fmu_runs(
        arm2_ssp: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "r.csv"
    assert main([str(arm2_ssp), "-q", "-o", str(out), "--set", "rotation.mode=2"]) == 2
    assert "rotation.mode: value 2 is above the maximum 1" in capsys.readouterr().err
    assert not out.exists()


def test_a_typo_does_not_hide_the_next_problem(arm2_ssp: Path,
                                                capsys: pytest.CaptureFixture) -> None:
    """Unknown names and unparsable values are problems of values, like a range: the
    structure is sound, so validate still initializes the components they do not
    concern and lists an FMU's own refusal in the same report."""
    code = main(["validate", str(arm2_ssp), "--set", "rotation.PP=2",
                 "--set", "body.K_body=abc", "--set", "nobody.x=1",
                 "--set", "planner.via_times=0 1 5"])
    err = [line.removeprefix(f"{arm2_ssp}: ")
           for line in capsys.readouterr().err.strip().splitlines()]
    assert code == 2
    assert err[0] == ("--set rotation.PP=2: component 'rotation' has no variable 'PP' "
                      "(did you mean 'rotation.P'?)")
    assert err[1].startswith("--set body.K_body=abc -> body.K_body: ")
    assert err[2].startswith("--set nobody.x=1: 'nobody.x' names no component of the system")
    assert err[3:] == [
        "component 'planner' failed to initialize: fmi2ExitInitializationMode returned "
        "fatal: [error] invalid parameter: rotation.via has 4 value(s) but via_times has 3",
        "4 problem(s)"]


def test_components_with_a_mistyped_value_are_not_instantiated(
        arm2_ssp: Path, instantiated: list[str]) -> None:
    with pytest.raises(SystemCheckError) as caught:
        check(arm2_ssp, RunSettings(overrides=(("rotation.PP", "2"), ("nobody.x", "1"))),
              initialize=True)
    assert len(caught.value.problems) == 2
    assert sorted(instantiated) == ["body", "lateral", "planner", "stretch", "vertical"]


def test_a_structural_problem_beside_a_typo_stops_before_any_instance(
        folder: Path, instantiated: list[str]) -> None:
    """A missing FMU is a problem of the structure: with it, even the components whose
    values are fine get no call, although a typo is counted among the value problems."""
    write_probe_system(folder, probe(), probe("fine"), component("ghost", "NoSuchFmu"))
    with pytest.raises(SystemCheckError) as caught:
        check(folder, RunSettings(overrides=(("probe.nothing", "1"),)), initialize=True)
    assert len(caught.value.problems) == 2
    assert instantiated == []  # not even "fine"


def test_a_value_of_the_wrong_type_keeps_its_component_from_initializing(
        arm2_ssp: Path, instantiated: list[str]) -> None:
    with pytest.raises(SystemCheckError) as caught:
        check(arm2_ssp, RunSettings(overrides=(("rotation.U_max", "abc"),)), initialize=True)
    assert len(caught.value.problems) == 1 and "rotation.U_max" in caught.value.problems[0]
    assert sorted(instantiated) == ["body", "lateral", "planner", "stretch", "vertical"]
