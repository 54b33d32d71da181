"""What the arm2 FMUs declare beyond FMI's min/max, in vendor annotations: the limits a
parameter sets on an output (drawn by ``--plot``) and the only values an Integer
parameter may take (``planner.order`` 3 or 5, refused before the run otherwise)."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

from fmus.common.conforming_slave import ConformingSlave
from orchestrator import slave as slave_module
from orchestrator.cli import main
from orchestrator.diagnostics import LimitSpec, allowed_values, limit_specs
from orchestrator.errors import InputError, SystemCheckError, UsageError
from orchestrator.run import check
from orchestrator.settings import RunSettings

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def fmus(arm2_ssp: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The arm2 archive's FMUs by file name, copied out."""
    folder = tmp_path_factory.mktemp("declared")
    with zipfile.ZipFile(arm2_ssp) as archive:
        for name in archive.namelist():
            if name.endswith(".fmu"):
                (folder / Path(name).name).write_bytes(archive.read(name))
    return {p.name: p for p in folder.iterdir()}


def test_the_drives_declare_the_limits_their_parameters_set(fmus: dict[str, Path]) -> None:
    for name in ("JointMotorRevolute.fmu", "JointMotorPrismatic.fmu"):
        specs = set(limit_specs(fmus[name]))
        assert specs == {
            LimitSpec("i", "min", parameter="I_max", sign=-1.0),
            LimitSpec("i", "max", parameter="I_max"),
            LimitSpec("U_applied", "min", parameter="U_max", sign=-1.0),
            LimitSpec("U_applied", "max", parameter="U_max"),
            LimitSpec("T_winding", "max", parameter="T_max"),
            LimitSpec("peak_U", "max", parameter="U_max"),
            LimitSpec("peak_i", "max", parameter="I_max")}, name


def test_the_planner_allows_orders_3_and_5_only(fmus: dict[str, Path]) -> None:
    assert allowed_values(fmus["QuinticPlanner.fmu"]) == {"order": (3, 5)}
    assert allowed_values(fmus["JointMotorRevolute.fmu"]) == {}
    assert allowed_values(fmus["QuinticPlanner.fmu"].parent / "none.fmu") == {}


def test_order_4_is_refused_before_any_fmu_is_instantiated(
        arm2_ssp: Path, tmp_path: Path, capsys: pytest.CaptureFixture,
        monkeypatch: pytest.MonkeyPatch) -> None:
    instantiated: list[str] = []
    monkeypatch.setattr(slave_module.FmuSlave, "instantiate",
                        lambda self, *a: instantiated.append(self.name))
    out = tmp_path / "r.csv"
    assert main([str(arm2_ssp), "-q", "-o", str(out), "--set", "planner.order=4"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("orchestrate: error: --set planner.order=4 -> planner.order: value 4 is "
                   "not one of the values the FMU accepts (3, 5)")
    assert instantiated == [] and not out.exists()
    for order in ("3", "5"):  # the allowed ones pass the check
        check(arm2_ssp, RunSettings(overrides=(("planner.order", order),)))


def test_a_sweep_over_order_4_is_refused_before_it_starts(arm2_ssp: Path) -> None:
    import orchestrator

    with pytest.raises(UsageError, match=r"case 1 \(grid\): planner.order=4 -> "
                                         r"planner.order: value 4 is not one of"):
        orchestrator.sweep(arm2_ssp, grid={"planner.order": [3, 4, 5]}, dry_run=True)


def test_info_shows_the_allowed_values(arm2_ssp: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["info", str(arm2_ssp), "planner.order", "--json"]) == 0
    import json

    (row,) = json.loads(capsys.readouterr().out)["variables"]
    assert row["range"] == "{3, 5}"


def _planner_with(fmu: Path, dest: Path, values: str, name: str = "order") -> Path:
    """A copy of the planner whose allowed-values annotation lists ``values``."""
    with zipfile.ZipFile(fmu) as source:
        members = {n: source.read(n) for n in source.namelist()}
    text = members["modelDescription.xml"].decode()
    text = text.replace('<Variable name="order" values="3 5"',
                        f'<Variable name="{name}" values="{values}"')
    members["modelDescription.xml"] = text.encode()
    with zipfile.ZipFile(dest, "w") as target:
        for member, data in members.items():
            target.writestr(member, data)
    return dest


@pytest.mark.parametrize(("values", "name", "message"), [
    ("3 five", "order", "values='3 five': needs a name and whole numbers"),
    ("", "order", "needs a name and whole numbers"),
    ("1 2", "via_times", "lists 'via_times', which is a String, not an Integer"),
    ("1 2", "nothing", "lists 'nothing', which is not a variable"),
])
def test_a_broken_annotation_is_a_problem_of_its_component(
        fmus: dict[str, Path], tmp_path: Path, values: str, name: str, message: str) -> None:
    from orchestrator.system import load_component

    fmu = _planner_with(fmus["QuinticPlanner.fmu"], tmp_path / "QuinticPlanner.fmu",
                        values, name)
    problems: list[str] = []
    assert load_component("planner", fmu, problems, "x.ssd:1") is None
    assert len(problems) == 1 and message in problems[0], problems


class _Bare(ConformingSlave):
    def do_step(self, current_time: float, step_size: float) -> bool:
        return True


def test_declare_refuses_misplaced_declarations() -> None:
    slave = _Bare(instance_name="t", resources=None)
    with pytest.raises(ValueError, match="Integer parameters only"):
        slave.declare("x", "parameter", allowed=(1, 2))  # a Real
    with pytest.raises(ValueError, match="Integer parameters only"):
        slave.declare("n", "output", kind="Integer", allowed=(1, 2))
    with pytest.raises(ValueError, match="Integer parameters only, at least one"):
        slave.declare("m", "parameter", kind="Integer", allowed=())
    with pytest.raises(ValueError, match="outputs only, keys min and max"):
        slave.declare("y", "parameter", limits={"max": "x"})
    with pytest.raises(ValueError, match="outputs only, keys min and max"):
        slave.declare("z", "output", limits={"top": "x"})


def test_a_check_with_order_4_lists_it_with_the_other_problems(arm2_ssp: Path) -> None:
    with pytest.raises(SystemCheckError) as caught:
        check(arm2_ssp, RunSettings(overrides=(("planner.order", "4"),
                                               ("rotation.U_max", "-1"))))
    assert [p.split(" -> ")[1].split(":")[0] for p in caught.value.problems] == [
        "planner.order", "rotation.U_max"]
    assert isinstance(caught.value, InputError)


def test_a_rebuilt_fmu_is_read_again(tmp_path: Path) -> None:
    """The cache is keyed by the file's time and size: an FMU rebuilt in place (another
    size, or the same size at another time) gives its new values."""
    import os

    fmu = tmp_path / "m.fmu"

    def write(values: str, mtime_ns: int) -> None:
        with zipfile.ZipFile(fmu, "w") as archive:
            archive.writestr("modelDescription.xml", (
                '<fmiModelDescription><VendorAnnotations><Tool name="org.arm2-cosim.values">'
                f'<AllowedValues><Variable name="n" values="{values}"/></AllowedValues>'
                "</Tool></VendorAnnotations></fmiModelDescription>"))
        os.utime(fmu, ns=(mtime_ns, mtime_ns))

    write("3 5", 1_000_000_000)
    assert allowed_values(fmu) == {"n": (3, 5)}
    write("3 5 7", 1_000_000_000)  # another size, the same time
    assert allowed_values(fmu) == {"n": (3, 5, 7)}
    write("3 5 8", 2_000_000_000)  # the same size, another time
    assert allowed_values(fmu) == {"n": (3, 5, 8)}
