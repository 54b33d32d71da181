"""Shared fixtures: FMUs built once per test session into a temporary folder."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from fmus.build import FMU_SOURCES, build_all

REPO = Path(__file__).resolve().parents[1]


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
