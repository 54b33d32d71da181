"""Shared fixtures: FMUs built once per test session into a temporary folder."""

from __future__ import annotations

import importlib
import os
import shutil
import sys
import tempfile
from pathlib import Path

import pytest

from fmus.build import FMU_SOURCES, build_all

REPO = Path(__file__).resolve().parents[1]

# The tests' own FMU cache (orchestrator.cache): a fresh folder per session, removed at
# its end, so that no test reads what another session stored or writes into ~/.cache.
_CACHE = tempfile.mkdtemp(prefix="orchestrate-test-cache-")
os.environ["ORCHESTRATE_CACHE_DIR"] = _CACHE


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    shutil.rmtree(_CACHE, ignore_errors=True)

# Inside a built FMU the shared base and the models are top-level modules (``conforming_slave``,
# ``joint_motor_model``, ...), beside the slave class. In this process they are one
# module object under both names: a slave class imported in-process, or an FMU loaded
# by fmpy in-process, then runs the very code that the package name refers to, which is
# the code mutation testing instruments (mutmut maps tests to ``fmus.common.conforming_slave``).
SHARED_MODULES = {"conforming_description": "fmus.common.conforming_description",
                  "conforming_slave_state": "fmus.common.conforming_slave_state",
                  "conforming_slave": "fmus.common.conforming_slave",
                  "joint_motor_plant": "fmus.joint_motor.joint_motor_plant",
                  "joint_motor_energy": "fmus.joint_motor.joint_motor_energy",
                  "joint_motor_control": "fmus.joint_motor.joint_motor_control",
                  "joint_motor_limits": "fmus.joint_motor.joint_motor_limits",
                  "joint_motor_friction": "fmus.joint_motor.joint_motor_friction",
                  "joint_motor_model": "fmus.joint_motor.joint_motor_model",
                  "body_tilt_arm": "fmus.body_tilt.body_tilt_arm",
                  "body_tilt_model": "fmus.body_tilt.body_tilt_model",
                  "quintic_planner_model": "fmus.quintic_planner.quintic_planner_model"}
for _top_level, _package_name in SHARED_MODULES.items():
    sys.modules.setdefault(_top_level, importlib.import_module(_package_name))


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Folder holding the built FMUs (JointMotorRevolute/Prismatic, QuinticPlanner, BodyTilt)."""
    dest = tmp_path_factory.mktemp("fmus")
    build_all(dest)
    return dest


@pytest.fixture(scope="session")
def slave_modules() -> None:
    """Put the FMU source folders on sys.path so the slave classes import in-process."""
    for source in FMU_SOURCES.values():
        for folder in (source.folder, source.folder.parent / "common"):
            if str(folder) not in sys.path:
                sys.path.insert(0, str(folder))


@pytest.fixture(scope="session")
def arm2_ssp(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The arm2 SSP archive, freshly built from ssp/arm2 and the FMU sources."""
    from arm2.build import build_ssp

    return build_ssp(tmp_path_factory.mktemp("ssp") / "arm2.ssp")
