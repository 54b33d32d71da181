"""Build products from source: the FMUs and the arm2 SSP archive.

``orchestrate build`` rebuilds everything; ``orchestrate ssp/arm2.ssp`` on a fresh
clone builds the archive first when it is missing (:func:`ensure_built`). Both are
deterministic: the same sources give byte-identical FMUs and archive.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from fmus.build import write_zip

from .errors import SspFormatError, UsageError

REPO = Path(__file__).resolve().parent.parent
SSP_SOURCES = REPO / "ssp" / "arm2"
SSP_ARCHIVE = REPO / "ssp" / "arm2.ssp"
SSP_FMUS = {"JointMotor": "JointMotor.fmu", "QuinticPlanner": "QuinticPlanner.fmu",
            "BodyTilt": "BodyTilt.fmu"}


def build_fmus(dest: Path) -> list[Path]:
    """Build and validate the three FMUs into ``dest``."""
    from fmpy.validation import validate_fmu

    from fmus.build import build_all

    paths = build_all(Path(dest))
    for path in paths:
        problems = validate_fmu(str(path))
        if problems:
            raise SspFormatError(f"{path}: built FMU is invalid: {problems[0]}")
    return paths


def build_ssp(archive: Path = SSP_ARCHIVE, sources: Path = SSP_SOURCES) -> Path:
    """Pack ``sources`` (SSD, SSVs) plus freshly built FMUs into ``archive``."""
    with tempfile.TemporaryDirectory(prefix="arm2_fmus_") as tmp:
        fmus = {p.name: p.read_bytes() for p in build_fmus(Path(tmp))}
    entries: list[tuple[str, bytes]] = []
    for path in sorted(sources.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            entries.append((path.relative_to(sources).as_posix(), path.read_bytes()))
    for name, data in fmus.items():
        entries.append((f"resources/{name}", data))
    return write_zip(archive, entries)


def build_everything(dest: Path) -> list[str]:
    """``orchestrate build``: FMUs into ``dest``, then the arm2 SSP; report lines."""
    lines = [f"built {p} (validate_fmu: no problems)" for p in build_fmus(dest)]
    if (SSP_SOURCES / "SystemStructure.ssd").is_file():
        lines.append(f"built {build_ssp()}")
    return lines


def _newest_source_time() -> float:
    """Modification time of the newest file the arm2 archive is built from."""
    fmus = REPO / "fmus"
    paths = [p for p in SSP_SOURCES.rglob("*") if p.is_file()]
    paths += [p for p in fmus.rglob("*") if p.suffix in (".py", ".md") and p.is_file()]
    return max(p.stat().st_mtime for p in paths)


def ensure_built(path: Path) -> Path | None:
    """Build the project's own SSP archive when ``path`` is it and it is missing or
    older than its sources (SSD, SSVs, FMU code); returns the archive if built.

    Pointing at the source folder ``ssp/arm2`` itself, which holds no FMUs, gets a
    one-line hint instead of six "FMU not found" problems.
    """
    path = Path(path)
    if not (SSP_SOURCES / "SystemStructure.ssd").is_file():
        return None
    if path.resolve() == SSP_SOURCES.resolve() and not (SSP_SOURCES / "resources").is_dir():
        archive = (SSP_ARCHIVE.relative_to(REPO) if SSP_ARCHIVE.is_relative_to(REPO)
                   else SSP_ARCHIVE)
        raise UsageError(f"{path} holds the sources of {SSP_ARCHIVE.name} (no FMUs); run "
                         f"'orchestrate {archive}', which builds it")
    if path.suffix.lower() != ".ssp" or path.resolve() != SSP_ARCHIVE.resolve():
        return None
    if path.exists() and path.stat().st_mtime >= _newest_source_time():
        return None
    return build_ssp(SSP_ARCHIVE)
