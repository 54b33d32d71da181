"""Products: SSP archives built from sources, rebuilt automatically when stale.

A *product* (:class:`Product`) is an SSP archive that a system built on this master
can make from its sources: an SSP folder (SSD, SSVs) plus the FMUs its builder makes.
Products are registered as package entry points (group ``orchestrator.products``, see
:mod:`orchestrator.plugins`); ``orchestrate build`` builds every registered product
(:func:`build_product`) and ``orchestrate ARCHIVE`` builds the archive of a product
first when it is missing or was built from other sources (:func:`ensure_built`). The
master itself knows no product: everything product-specific is in the recipe.

Whether an archive is current is decided by content, never by file times: the archive
carries a build manifest (``resources/build-manifest.json``), the SHA-256 of every file
that went into it — every file of the SSP folder, every input the product names (FMU
sources, the builder modules), this module — plus the product's build settings (tool
versions, ``SOURCE_DATE_EPOCH``). The archive is rebuilt when the manifest of the
current sources differs from the stored one (``cp -p`` of an edited file, a
``git checkout`` that restores old times, a deleted or added SSV all count).

Builds may run at the same time (several ``orchestrate build``, several runs that find
the archive out of date): the product's writer puts every archive in a temporary file
of its own and renames it into place, and the decision to rebuild is taken under an
exclusive lock beside the archive (``.NAME.ssp.lock``), so one process builds and the
others wait and then find it current.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import SspFormatError, UsageError
from .result_files import OutputLock
from .scratch import temporary_folder

MANIFEST_ENTRY = "resources/build-manifest.json"
MANIFEST_FORMAT = 1
SSD_NAME = "SystemStructure.ssd"
# This module decides how an archive is laid out, so it is one of every archive's inputs.
_BUILDER_LABEL = f"builder/{Path(__file__).parent.name}/{Path(__file__).name}"


@dataclass(frozen=True)
class Product:
    """The recipe of one SSP archive built from sources.

    Attributes
    ----------
    name : str
        Short name (the entry point's name), used in messages and temporary folders.
    archive : Path
        Where the archive goes; a run of exactly this path rebuilds it when stale.
    sources : Path
        The SSP folder (``SystemStructure.ssd``, ``.ssv`` sets, ...) packed as the
        archive's root. A product whose folder is absent (an installed copy without
        sources) is never built.
    build_fmus : callable
        ``build_fmus(dest) -> list[Path]``: build the product's FMUs into the folder
        ``dest``; they are packed under ``resources/``. Raises
        :class:`~orchestrator.errors.BuildFailedError` when a source does not build.
    inputs : callable
        ``inputs() -> {label: Path}``: every other file the archive is made of (the
        files embedded in each FMU, the builder modules), labelled independently of
        where the checkout is, e.g. ``fmu/MODEL/resources/model.py``.
    write_zip : callable
        ``write_zip(target, [(name, bytes), ...]) -> target``: the product's
        reproducible zip writer. It must write to a temporary file of its own beside
        ``target`` and rename it into place, so that concurrent builds never share a
        file and a reader sees the old archive or the new complete one.
    settings : callable
        ``settings() -> {key: JSON value}``: what else decides the bytes (tool
        versions, ``SOURCE_DATE_EPOCH``); stored in the manifest beside ``files``.
    default_metrics : Path, optional
        A metric file (docs/metrics.md) that a sweep of ``archive`` computes when it is
        given no metrics of its own (:func:`orchestrator.plugins.product_default_metrics`);
        usually a file of ``sources``, so that the archive carries it too.
    """

    name: str
    archive: Path
    sources: Path
    build_fmus: Callable[[Path], list[Path]]
    inputs: Callable[[], Mapping[str, Path]]
    write_zip: Callable[[Path, list[tuple[str, bytes]]], Path]
    settings: Callable[[], Mapping[str, Any]] = field(default=dict)
    default_metrics: Path | None = None

    @property
    def buildable(self) -> bool:
        """True when the SSP sources are present (a source checkout)."""
        return (Path(self.sources) / SSD_NAME).is_file()


def registered_products() -> dict[str, Product]:
    """Every product installed through the ``orchestrator.products`` entry points,
    by name (see :mod:`orchestrator.plugins`)."""
    from .plugins import PRODUCTS_GROUP, load_group

    return load_group(PRODUCTS_GROUP, Product)


def build_fmus(product: Product, dest: Path) -> list[Path]:
    """Build the product's FMUs into ``dest`` and validate each with fmpy."""
    from fmpy.validation import validate_fmu

    paths = product.build_fmus(Path(dest))
    for path in paths:
        problems = validate_fmu(str(path))
        if problems:
            raise SspFormatError(f"{path}: built FMU is invalid: {problems[0]}")
    return paths


def _source_files(sources: Path) -> list[tuple[str, Path]]:
    """(archive name, file) of every file packed from the SSP folder ``sources``."""
    return [(path.relative_to(sources).as_posix(), path)
            for path in sorted(Path(sources).rglob("*"))
            if path.is_file() and "__pycache__" not in path.parts]


def _sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def source_manifest(product: Product) -> dict:
    """What an archive of ``product`` built now from the current sources is made of.

    Returns
    -------
    dict
        ``format``, the product's :attr:`~Product.settings` and ``files``: label ->
        SHA-256 hex digest, labels ``ssp/<path in the archive>`` for the SSP folder,
        the product's own input labels and ``builder/orchestrator/artifacts.py``.
        Labels do not depend on where the files are, so a moved checkout is current.
    """
    files = {f"ssp/{name}": _sha256(path) for name, path in _source_files(product.sources)}
    files.update({label: _sha256(path) for label, path in sorted(product.inputs().items())})
    files[_BUILDER_LABEL] = _sha256(Path(__file__))
    return {"format": MANIFEST_FORMAT, **product.settings(), "files": files}


def stored_manifest(archive: Path) -> dict | None:
    """The build manifest inside ``archive``; None when it has none or is unreadable."""
    try:
        with zipfile.ZipFile(archive) as packed:
            return json.loads(packed.read(MANIFEST_ENTRY))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def build_archive(product: Product, archive: Path | None = None) -> Path:
    """Pack the product's SSP folder, freshly built FMUs and the build manifest into
    ``archive`` (default: the product's). Not locked: see :func:`build_product`."""
    archive = Path(product.archive if archive is None else archive)
    manifest = source_manifest(product)
    with temporary_folder(f"orchestrate_{product.name}_fmus_") as tmp:  # reaped after a crash
        fmus = {path.name: path.read_bytes() for path in build_fmus(product, Path(tmp))}
    entries = [(name, path.read_bytes()) for name, path in _source_files(product.sources)]
    entries += [(f"resources/{name}", data) for name, data in fmus.items()]
    text = json.dumps(manifest, indent=1, sort_keys=True) + "\n"
    entries.append((MANIFEST_ENTRY, text.encode()))
    return product.write_zip(archive, entries)


def build_product(product: Product, dest: Path) -> list[str]:
    """``orchestrate build`` of one product: its FMUs into ``dest``, then its archive
    (only from a source checkout); returns the report lines."""
    lines = [f"built {path} (validate_fmu: no problems)"
             for path in build_fmus(product, Path(dest))]
    if product.buildable:
        with OutputLock(product.archive, wait=True):  # one build of the archive at a time
            lines.append(f"built {build_archive(product)}")
    return lines


def is_current(archive: Path, product: Product) -> bool:
    """True when ``archive`` exists and was built from exactly the current sources."""
    return Path(archive).is_file() and stored_manifest(archive) == source_manifest(product)


def _display(path: Path) -> str:
    """``path`` relative to the working directory when it is below it."""
    path = Path(path).resolve()
    return str(path.relative_to(Path.cwd()) if path.is_relative_to(Path.cwd()) else path)


def ensure_built(path: Path, products: Iterable[Product] | None = None) -> Path | None:
    """Build the archive ``path`` when it is a product's archive and is missing or its
    build manifest differs from the current sources (see the module docstring);
    returns the archive if built, None when nothing was done.

    Parameters
    ----------
    path : Path
        What a run was given: an archive, an SSP folder or an ``.ssd`` file.
    products : iterable of Product, optional
        Default: :func:`registered_products`.

    Pointing at a product's SSP source folder itself, which holds no FMUs, gets a
    one-line hint instead of one "FMU not found" problem per component.
    """
    path = Path(path)
    candidates = registered_products().values() if products is None else products
    for product in candidates:
        if not product.buildable:
            continue
        sources = Path(product.sources)
        if path.resolve() == sources.resolve() and not (sources / "resources").is_dir():
            raise UsageError(f"{path} holds the sources of {Path(product.archive).name} (no "
                             f"FMUs); run 'orchestrate {_display(product.archive)}', which "
                             "builds it")
        if path.suffix.lower() == ".ssp" and path.resolve() == Path(product.archive).resolve():
            return _rebuild_if_stale(product)
    return None


def _rebuild_if_stale(product: Product) -> Path | None:
    if is_current(product.archive, product):
        return None
    # Concurrent runs decide under one lock: the first rebuilds, the others wait and
    # then find the archive current (every build writes its own temporary file).
    with OutputLock(product.archive, wait=True):
        if is_current(product.archive, product):
            return None
        return build_archive(product)
