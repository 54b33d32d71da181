"""The code the in-process FMU tests run is the code mutation testing instruments.

mutmut instruments ``fmus.common.conforming_slave`` and ``fmus.<fmu>.<fmu>_model`` and maps a
test to a mutant by the module name of the functions it calls. The slave classes import
those modules under their top-level names (as inside a built FMU); ``tests/conftest.py``
makes both names one module object. Without that, the shared base's mutants are never
reached by any test and all count as "not covered".
"""

from __future__ import annotations

import importlib
import sys

import pytest

from tests.conftest import SHARED_MODULES


@pytest.mark.parametrize("top_level", sorted(SHARED_MODULES))
def test_top_level_name_is_the_package_module(top_level: str) -> None:
    assert sys.modules[top_level] is importlib.import_module(SHARED_MODULES[top_level])


@pytest.mark.parametrize(("slave_module", "model_module", "names"), [
    ("BodyTilt", "fmus.body_tilt.body_tilt_model", ("BodyTiltModel", "gravity_loads")),
    ("QuinticPlanner", "fmus.quintic_planner.quintic_planner_model", ("ViaPlan",)),
    ("joint_motor_slave", "fmus.joint_motor.joint_motor_model", ("JointDrive",)),
])
def test_slave_classes_use_the_package_modules(slave_modules: None, slave_module: str,
                                               model_module: str,
                                               names: tuple[str, ...]) -> None:
    slave = importlib.import_module(slave_module)
    model = importlib.import_module(model_module)
    shared = importlib.import_module("fmus.common.conforming_slave")
    assert slave.ConformingSlave is shared.ConformingSlave
    assert slave.ParameterError is shared.ParameterError
    for name in names:
        assert getattr(slave, name) is getattr(model, name), name
    # The function a mutant replaces is looked up by this qualified module name.
    assert shared.ConformingSlave.__module__ == "fmus.common.conforming_slave"


@pytest.mark.integration
def test_the_runner_runs_named_mutants_in_a_fresh_copy() -> None:
    """``python -m tools.mutation ... --mutants`` in a fresh scratch copy runs the named
    mutants (mutmut's first statistics run in a fresh copy cannot import the copied
    ``tests`` package; the runner lets a dry run create ``mutants/`` first)."""
    import subprocess

    pytest.importorskip("mutmut")
    from tests.conftest import REPO

    done = subprocess.run(
        [sys.executable, "-m", "tools.mutation", "orchestrator/ssp/units.py", "--tests",
         "tests/orchestrator/ssp/test_units.py", "--max-children", "1", "--mutants",
         "orchestrator.ssp.units.x_*__mutmut_1"],
        cwd=REPO, capture_output=True, text=True, timeout=600, check=False)
    assert ("mutants: 2 run, killed 2, survived 0, not covered by the selected tests 0"
            in done.stdout), done.stdout[-2000:] + done.stderr[-2000:]


# == the runner's --functions: which mutants a function key selects ===================

def test_runner_function_keys_select_the_mutants_of_those_functions_only() -> None:
    from tools.mutation import function_key, of_functions

    names = ["fmus.m.x_joint_moment__mutmut_1", "fmus.m.x_joint_moment_rate__mutmut_1",
             "fmus.m.x\u01c1JointDrive\u01c1advance__mutmut_12",
             "fmus.m.x\u01c1JointDrive\u01c1advance_to__mutmut_1",
             "fmus.m.x\u01c1Other\u01c1advance__mutmut_2",
             "orchestrator.teardown.x_install__mutmut_1"]
    assert function_key("JointDrive.advance") == "x\u01c1JointDrive\u01c1advance__mutmut_"
    assert of_functions(names, ["joint_moment"]) == names[:1]
    assert of_functions(names, ["JointDrive.advance", "orchestrator.teardown."]) == [
        names[2], names[5]]
    assert of_functions(names, ["x\u01c1Other\u01c1"]) == [names[4]]  # a fragment as is
