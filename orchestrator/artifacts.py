"""Build products from source: the FMUs and the arm2 SSP archive.

``orchestrate build`` rebuilds everything; ``orchestrate ssp/arm2.ssp`` builds the
archive first when it is missing or was built from other sources
(:func:`ensure_built`). Both are deterministic: the same sources give byte-identical
FMUs and archive.

Whether the archive is current is decided by content, never by file times: the
archive carries a build manifest (``resources/build-manifest.json``), the SHA-256 of
every file that went into it — the SSD and SSVs, every file embedded in each FMU
(slave, model modules, the shared base, pythonfmu's Python files and export
binaries, the readme), the two builder modules — plus the pythonfmu version and
``SOURCE_DATE_EPOCH``. The archive is rebuilt when the manifest of the current
sources differs from the stored one (``cp -p`` of an edited file, a ``git checkout``
that restores old times, a deleted or added SSV all count).

Builds may run at the same time (several ``orchestrate build``, several runs that find
the archive out of date): every archive is written to a temporary file of its own and
renamed into place (:func:`fmus.build.write_zip`), and the decision to rebuild
``ssp/arm2.ssp`` is taken under an exclusive lock (``ssp/.arm2.ssp.lock``), so one
process builds and the others wait and then find it current.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import zipfile
from pathlib import Path

import pythonfmu

import fmus.build as fmu_build
from fmus.build import write_zip

from .errors import BuildFailedError, SspFormatError, UsageError
from .outputs import OutputLock

REPO = Path(__file__).resolve().parent.parent
SSP_SOURCES = REPO / "ssp" / "arm2"
SSP_ARCHIVE = REPO / "ssp" / "arm2.ssp"
SSP_FMUS = {"JointMotorRevolute": "JointMotorRevolute.fmu",
            "JointMotorPrismatic": "JointMotorPrismatic.fmu",
            "QuinticPlanner": "QuinticPlanner.fmu", "BodyTilt": "BodyTilt.fmu"}
MANIFEST_ENTRY = "resources/build-manifest.json"
MANIFEST_FORMAT = 1


def build_fmus(dest: Path) -> list[Path]:
    """Build and validate the three FMUs into ``dest``."""
    from fmpy.validation import validate_fmu

    try:
        paths = fmu_build.build_all(Path(dest))
    except fmu_build.BuildError as err:  # a source that does not import, a bad declaration
        raise BuildFailedError(f"cannot build the FMUs from their sources: {err}") from None
    for path in paths:
        problems = validate_fmu(str(path))
        if problems:
            raise SspFormatError(f"{path}: built FMU is invalid: {problems[0]}")
    return paths


def _ssp_source_files(sources: Path) -> list[tuple[str, Path]]:
    """(archive name, file) of every source file packed from ``sources``."""
    return [(path.relative_to(sources).as_posix(), path)
            for path in sorted(Path(sources).rglob("*"))
            if path.is_file() and "__pycache__" not in path.parts]


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def source_manifest(sources: Path | None = None) -> dict:
    """What an archive built now from ``sources`` (default :data:`SSP_SOURCES`) and the
    current FMU sources is made of.

    Returns
    -------
    dict
        ``format``, ``pythonfmu`` (version), ``source_date_epoch`` and ``files``:
        label -> SHA-256 hex digest, labels ``ssp/<path in the archive>``,
        ``fmu/<model>/<path in the FMU>`` and ``builder/<module file>``. Labels do
        not depend on where the files are, so a moved checkout is still current.
    """
    sources = SSP_SOURCES if sources is None else Path(sources)
    files = {f"ssp/{name}": _sha256(path) for name, path in _ssp_source_files(sources)}
    binaries = fmu_build._export_binaries()
    for model, source in sorted(fmu_build.FMU_SOURCES.items()):
        embedded = {f"resources/{arc}": path for arc, path in source.embedded_files().items()}
        embedded.update({f"binaries/{platform}/{path.name}": path
                         for platform, path in binaries})
        files.update({f"fmu/{model}/{arc}": _sha256(path)
                      for arc, path in sorted(embedded.items())})
    for module in (Path(fmu_build.__file__), Path(__file__)):
        files[f"builder/{module.name}"] = _sha256(module)
    return {"format": MANIFEST_FORMAT, "pythonfmu": pythonfmu.__version__,
            "source_date_epoch": os.environ.get("SOURCE_DATE_EPOCH"), "files": files}


def stored_manifest(archive: Path) -> dict | None:
    """The build manifest inside ``archive``; None when it has none or is unreadable."""
    try:
        with zipfile.ZipFile(archive) as packed:
            return json.loads(packed.read(MANIFEST_ENTRY))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def build_ssp(archive: Path = SSP_ARCHIVE, sources: Path = SSP_SOURCES) -> Path:
    """Pack ``sources`` (SSD, SSVs) plus freshly built FMUs and the build manifest
    into ``archive``."""
    manifest = source_manifest(sources)
    with tempfile.TemporaryDirectory(prefix="arm2_fmus_") as tmp:
        fmus = {p.name: p.read_bytes() for p in build_fmus(Path(tmp))}
    entries = [(name, path.read_bytes()) for name, path in _ssp_source_files(sources)]
    for name, data in fmus.items():
        entries.append((f"resources/{name}", data))
    text = json.dumps(manifest, indent=1, sort_keys=True) + "\n"
    entries.append((MANIFEST_ENTRY, text.encode()))
    return write_zip(archive, entries)


def build_everything(dest: Path) -> list[str]:
    """``orchestrate build``: FMUs into ``dest``, then the arm2 SSP; report lines."""
    lines = [f"built {p} (validate_fmu: no problems)" for p in build_fmus(dest)]
    if (SSP_SOURCES / "SystemStructure.ssd").is_file():
        with OutputLock(SSP_ARCHIVE, wait=True):  # one build of the archive at a time
            lines.append(f"built {build_ssp(SSP_ARCHIVE, SSP_SOURCES)}")
    return lines


def is_current(archive: Path, sources: Path | None = None) -> bool:
    """True when ``archive`` exists and was built from exactly the current sources."""
    return Path(archive).is_file() and stored_manifest(archive) == source_manifest(sources)


def ensure_built(path: Path) -> Path | None:
    """Build the project's own SSP archive when ``path`` is it and it is missing or its
    build manifest differs from the current sources (see the module docstring);
    returns the archive if built.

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
    if is_current(path, SSP_SOURCES):
        return None
    # Concurrent runs decide under one lock: the first rebuilds, the others wait and
    # then find the archive current (every build writes its own temporary file).
    with OutputLock(SSP_ARCHIVE, wait=True):
        if is_current(path, SSP_SOURCES):
            return None
        return build_ssp(SSP_ARCHIVE, SSP_SOURCES)
