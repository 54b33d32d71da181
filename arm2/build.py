"""arm2's product: the recipe of ``ssp/arm2.ssp``.

The archive packs the SSP folder ``ssp/arm2`` (SSD, ``.ssv`` sets) with the four FMUs
that :mod:`fmus.build` makes from ``fmus/`` (JointMotorRevolute, JointMotorPrismatic,
QuinticPlanner, BodyTilt). The orchestrator's generic machinery
(:mod:`orchestrator.artifacts`) decides when it is stale, locks and builds it; this
module only says which sources, which FMUs and where the archive goes. It is
registered as the entry point ``arm2`` of the group ``orchestrator.products``.
"""

from __future__ import annotations

import os
from pathlib import Path

import pythonfmu

import fmus.build as fmu_build
from orchestrator.artifacts import Product, build_archive
from orchestrator.errors import BuildFailedError

REPO = Path(__file__).resolve().parent.parent
SSP_SOURCES = REPO / "ssp" / "arm2"
SSP_ARCHIVE = REPO / "ssp" / "arm2.ssp"


def _build_fmus(dest: Path) -> list[Path]:
    """The four FMUs into ``dest``; a source that does not build is a BuildFailedError."""
    try:
        return fmu_build.build_all(Path(dest))
    except fmu_build.BuildError as err:  # a source that does not import, a bad declaration
        raise BuildFailedError(f"cannot build the FMUs from their sources: {err}") from None


def _inputs() -> dict[str, Path]:
    """Every file embedded in each FMU, and the two builder modules, by label."""
    files: dict[str, Path] = {}
    binaries = fmu_build.export_binaries()
    for model, source in sorted(fmu_build.FMU_SOURCES.items()):
        embedded = {f"resources/{arc}": path for arc, path in source.embedded_files().items()}
        embedded.update({f"binaries/{platform}/{path.name}": path
                         for platform, path in binaries})
        files.update({f"fmu/{model}/{arc}": path for arc, path in sorted(embedded.items())})
    for module in (Path(fmu_build.__file__), Path(__file__)):
        files[f"builder/{module.parent.name}/{module.name}"] = module
    return files


def _settings() -> dict[str, object]:
    """What decides the bytes besides the files: pythonfmu's version, the zip dates."""
    return {"pythonfmu": pythonfmu.__version__,
            "source_date_epoch": os.environ.get("SOURCE_DATE_EPOCH")}


PRODUCT = Product(name="arm2", archive=SSP_ARCHIVE, sources=SSP_SOURCES,
                  build_fmus=_build_fmus, inputs=_inputs, write_zip=fmu_build.write_zip,
                  settings=_settings,
                  # the drives' peaks, tracking errors, tilt ranges ... of every case of a
                  # sweep of ssp/arm2.ssp given no metrics (docs/metrics.md)
                  default_metrics=SSP_SOURCES / "default.metrics")


def build_ssp(archive: Path = SSP_ARCHIVE) -> Path:
    """Build the arm2 archive into ``archive`` (default ``ssp/arm2.ssp``), unlocked:
    for tests, benchmarks and references that want a fresh copy elsewhere."""
    return build_archive(PRODUCT, archive)
