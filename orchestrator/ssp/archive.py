"""Safe unpacking of ``.ssp`` and ``.fmu`` archives (zip files from anyone).

Only the members a run uses are unpacked: from an ``.ssp`` the SSD, the parameter sets
and FMUs it references; from an ``.fmu`` its ``modelDescription.xml``, the binaries of
this platform and ``resources/``. Before a byte is written every member used is
checked, and any problem is an :class:`~orchestrator.errors.SspFormatError` (exit 2)
naming the archive and the member:

* its name: no absolute path, drive letter, backslash, NUL or ``..`` part;
* not encrypted, and compressed with a method this reader implements (stored,
  deflate, bzip2, lzma; Deflate64 and others are refused);
* at most :data:`MAX_MEMBERS` members in the archive and at most
  :data:`MAX_UNPACKED_BYTES` unpacked in total (a zip bomb stops here, before its
  first byte; the declared sizes are what :mod:`zipfile` stops reading at, so a
  member cannot unpack to more than it declares);
* a corrupt compressed stream or a CRC mismatch found while unpacking.

Temporary folders are made under a base whose path is plain ASCII
(:func:`private_tempdir`): FMUs get their resource folder as a ``file:`` URI, and some
FMU runtimes (pythonfmu 0.7.0) decode a percent-encoded URI wrongly and crash. Each
holds a marker naming its owner process, so that one a crash left behind is reaped by a
later process (:mod:`orchestrator.scratch`); archives are unpacked into subfolders of
it, so no member can replace the marker.
"""

from __future__ import annotations

import hashlib
import os
import posixpath
import re
import shutil
import tempfile
import zipfile
import zlib
from collections import OrderedDict
from collections.abc import Iterable, Iterator
from pathlib import Path, PurePosixPath
from typing import Any

from .. import cache, scratch
from ..errors import SspFormatError

MAX_MEMBERS = 10_000
"""Members an archive may hold (a system of a few FMUs has tens; an FMU about 20)."""
MAX_UNPACKED_BYTES = 1 << 30
"""Bytes [B] the members used from one archive may unpack to (1 GiB)."""
SUPPORTED_COMPRESSION = {zipfile.ZIP_STORED: "stored", zipfile.ZIP_DEFLATED: "deflate",
                         zipfile.ZIP_BZIP2: "bzip2", zipfile.ZIP_LZMA: "lzma"}
_COMPRESSION_NAMES = {9: "Deflate64", 6: "implode", 12: "bzip2", 14: "lzma", 93: "zstd",
                      99: "AES (WinZip)"}
_PLAIN_PATH = re.compile(r"[A-Za-z0-9/._+-]+")
_CHUNK = 1 << 20


def is_plain_path(path: str | Path) -> bool:
    """True when ``path`` is spelled with ASCII letters, digits and ``/._+-`` only, so
    that its ``file:`` URI needs no percent-encoding."""
    return _PLAIN_PATH.fullmatch(str(path)) is not None


def private_tempdir(prefix: str) -> Path:
    """A new private temporary folder whose path is plain ASCII (:func:`is_plain_path`),
    marked with its owner (:func:`orchestrator.scratch.mark`); the caller removes it.

    The first of ``$TMPDIR`` (:func:`tempfile.gettempdir`), ``/tmp``, ``/var/tmp``,
    ``/dev/shm`` and the current folder that is plain and writable is used; if none
    is, the usual temporary folder. Folders of processes that ended without removing
    theirs are reaped first (:func:`orchestrator.scratch.reap_at_start`).
    """
    scratch.reap_at_start()
    for base in plain_temp_bases():
        try:
            folder = Path(tempfile.mkdtemp(prefix=prefix, dir=base))
        except OSError:
            continue
        scratch.mark(folder)
        return folder
    folder = Path(tempfile.mkdtemp(prefix=prefix))
    scratch.mark(folder)
    return folder


def private_tempfile(prefix: str, suffix: str) -> Path:
    """A new private, empty temporary file whose path is plain ASCII (where
    :func:`private_tempdir` would put a folder). The caller removes it.

    Its name names its owner (:func:`orchestrator.scratch.owned_prefix`), so a file
    left by a process that was killed is reaped by the next start like a folder."""
    prefix = scratch.owned_prefix(prefix)
    for base in plain_temp_bases():
        try:
            handle, name = tempfile.mkstemp(suffix=suffix, prefix=prefix, dir=base)
        except OSError:
            continue
        os.close(handle)
        return Path(name)
    handle, name = tempfile.mkstemp(suffix=suffix, prefix=prefix)
    os.close(handle)
    return Path(name)


def plain_temp_bases() -> Iterator[str]:
    """The first of ``$TMPDIR``, ``/tmp``, ``/var/tmp``, ``/dev/shm`` and the current
    folder that are plain and writable, in that order."""
    for base in (tempfile.gettempdir(), "/tmp", "/var/tmp", "/dev/shm", os.getcwd()):
        if is_plain_path(base) and os.path.isdir(base) and os.access(base, os.W_OK | os.X_OK):
            yield base


def member_problem(info: zipfile.ZipInfo) -> str | None:
    """Why member ``info`` may not be unpacked, or None."""
    name = info.filename
    if "\\" in name:
        return "has a backslash in its name (zip names use '/')"
    if "\x00" in name:
        return "has a NUL byte in its name"
    if name.startswith("/") or re.match(r"[A-Za-z]:", name):
        return "has an absolute path"
    if ".." in PurePosixPath(name).parts:
        return "escapes the archive ('..' in its path)"
    if info.flag_bits & 0x1:
        return "is encrypted"
    if info.compress_type not in SUPPORTED_COMPRESSION:
        method = _COMPRESSION_NAMES.get(info.compress_type, "unknown")
        return f"uses compression method {info.compress_type} ({method}), which is not supported"
    return None


def open_archive(path: Path, what: str = "archive", shown: str | None = None
                 ) -> zipfile.ZipFile:
    """Open zip ``path`` (called ``shown`` in messages); a file that is no readable zip,
    or one with more than :data:`MAX_MEMBERS` members, is an SspFormatError."""
    name = shown or str(path)
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as err:
        raise SspFormatError(f"{name}: not a readable {what}: {err}") from None
    if len(archive.infolist()) > MAX_MEMBERS:
        count = len(archive.infolist())
        archive.close()
        raise SspFormatError(f"{name}: {count} members, more than the {MAX_MEMBERS} an "
                             f"{what} may hold")
    return archive


def check_members(path: Path | str, archive: zipfile.ZipFile,
                  members: Iterable[zipfile.ZipInfo]) -> list[zipfile.ZipInfo]:
    """Check the names, encryption, compression and total declared size of
    ``members`` of ``archive`` (called ``path`` in messages); returns them as a list."""
    chosen = list(members)
    total = 0
    for info in chosen:
        problem = member_problem(info)
        if problem:
            raise SspFormatError(f"{path}: member '{info.filename}' {problem}")
        total += info.file_size
        if total > MAX_UNPACKED_BYTES:
            raise SspFormatError(
                f"{path}: member '{info.filename}': the members used unpack to more than "
                f"{MAX_UNPACKED_BYTES} bytes (a zip bomb?); refused")
    return chosen


def read_member(path: Path | str, archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> bytes:
    """The bytes of one checked member (for small members such as XML files)."""
    check_members(path, archive, [info])
    try:
        return archive.read(info)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, RuntimeError,
            NotImplementedError, ValueError) as err:
        raise SspFormatError(f"{path}: member '{info.filename}' cannot be unpacked: "
                             f"{_reason(err)}") from None


def _reason(err: BaseException) -> str:
    text = " ".join(str(err).split()) or type(err).__name__
    if isinstance(err, zlib.error):
        return f"corrupt compressed data ({text})"
    return text


def extract_members(path: Path | str, archive: zipfile.ZipFile,
                    members: Iterable[zipfile.ZipInfo], dest: Path) -> None:
    """Unpack the checked ``members`` into folder ``dest``, never more bytes than
    declared."""
    chosen = check_members(path, archive, members)
    dest = Path(dest)
    for info in chosen:
        target = dest.joinpath(*PurePosixPath(info.filename).parts)
        if info.is_dir():
            target.mkdir(parents=True, exist_ok=True)
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        try:
            with archive.open(info) as source, open(target, "wb") as sink:
                shutil.copyfileobj(source, sink, _CHUNK)
        except (zipfile.BadZipFile, zlib.error, EOFError, RuntimeError,
                NotImplementedError, ValueError) as err:
            raise SspFormatError(f"{path}: member '{info.filename}' cannot be unpacked: "
                                 f"{_reason(err)}") from None
        except OSError as err:
            raise SspFormatError(f"{path}: member '{info.filename}' cannot be written to "
                                 f"{target.parent}: {err.strerror or err}") from None


def _member(archive: zipfile.ZipFile, name: str) -> zipfile.ZipInfo | None:
    try:
        return archive.getinfo(name)
    except KeyError:
        return None


def fmu_members(archive: zipfile.ZipFile, platform: str | None = None) -> list[zipfile.ZipInfo]:
    """The members of an FMU that loading it needs: ``modelDescription.xml``,
    ``binaries/<platform>/`` and ``resources/`` (``platform`` default: fmpy's)."""
    if platform is None:
        import fmpy

        platform = fmpy.platform
    wanted = []
    for info in archive.infolist():
        name = info.filename
        if (name == "modelDescription.xml" or name.startswith(f"binaries/{platform}/")
                or name.startswith("resources/")):
            wanted.append(info)
    return wanted


#: FMUs this process has checked (:func:`check_fmu`) and read
#: (:func:`read_fmu_description`), by the SHA-256 of their bytes and the name messages
#: give them, most recent last: a system that instantiates one FMU several times (or a
#: sweep worker that runs one archive many times) checks and parses it once. Bounded
#: (:data:`KNOWN_FMUS`); a failure is never kept, so a broken FMU is reported every time.
KNOWN_FMUS = 32
#: The disk cache's kind of entry for FMU descriptions (:mod:`orchestrator.cache`).
DESCRIPTIONS_KIND = "fmu-descriptions"
_CHECKED: OrderedDict[tuple[str, str], None] = OrderedDict()
_DESCRIPTIONS: OrderedDict[tuple[str, str], Any] = OrderedDict()


def file_digest(path: Path) -> str:
    """SHA-256 of the file ``path``'s bytes, in hexadecimal."""
    with open(path, "rb") as stream:
        return hashlib.file_digest(stream, "sha256").hexdigest()


def _known(memo: OrderedDict[tuple[str, str], Any], key: tuple[str, str]) -> bool:
    """Whether ``key`` is in ``memo`` (then made its most recent entry)."""
    if key in memo:
        memo.move_to_end(key)
        return True
    return False


def _remember(memo: OrderedDict[tuple[str, str], Any], key: tuple[str, str],
              value: Any) -> None:
    memo[key] = value
    while len(memo) > KNOWN_FMUS:
        memo.popitem(last=False)


def check_fmu(fmu: Path, shown: str | None = None) -> None:
    """Check the members of FMU ``fmu`` that a run would unpack, and unpack (in
    memory) its ``modelDescription.xml``, so that a broken member is reported by name
    before fmpy reads the file; messages call the FMU ``shown`` (default: its path).
    A file that is no zip is left to the FMU loader. An FMU of the same bytes checked
    before under the same name is not checked again (:data:`KNOWN_FMUS`)."""
    if not zipfile.is_zipfile(fmu):
        return
    _check_by_digest(Path(fmu), shown or str(fmu), file_digest(Path(fmu)))


def _check_by_digest(fmu: Path, name: str, digest: str) -> None:
    """:func:`check_fmu` of a zip whose SHA-256 ``digest`` the caller has computed."""
    key = (digest, name)
    if _known(_CHECKED, key):
        return
    stored = cache.load(DESCRIPTIONS_KIND, _cache_key(digest))
    if stored is not None:  # these bytes passed every check before they were stored
        _remember(_DESCRIPTIONS, key, stored)
    else:
        _check_fmu_members(Path(fmu), name)
    _remember(_CHECKED, key, None)


def _check_fmu_members(fmu: Path, name: str) -> None:
    """:func:`check_fmu`'s checks, on every call."""
    with open_archive(Path(fmu), "FMU", name) as archive:
        # Every member name is checked, used or not: it says the FMU was made wrongly.
        for info in archive.infolist():
            problem = member_problem(info)
            if problem:
                raise SspFormatError(f"{name}: member '{info.filename}' {problem}")
        check_members(name, archive, fmu_members(archive))
        description = _member(archive, "modelDescription.xml")
        if description is not None:
            read_member(name, archive, description)


def extract_fmu(fmu: Path, dest: Path) -> Path:
    """Unpack what loading FMU ``fmu`` needs (:func:`fmu_members`) into ``dest``."""
    with open_archive(Path(fmu), "FMU") as archive:
        extract_members(Path(fmu), archive, fmu_members(archive), Path(dest))
    return Path(dest)


def extract_ssp(path: Path, dest: Path) -> Path:
    """Unpack ``SystemStructure.ssd`` of archive ``path`` and the members it
    references (component FMUs, parameter sets) into ``dest``; returns the SSD.

    References that name no member are left alone (the loader reports them); a
    reference that leaves the archive is refused by the SSD reader, not here.
    """
    path = Path(path)
    with open_archive(path, "SSP archive") as archive:
        for info in archive.infolist():
            problem = member_problem(info)
            if problem:
                raise SspFormatError(f"{path}: member '{info.filename}' {problem}")
        ssd_info = _member(archive, "SystemStructure.ssd")
        if ssd_info is None:
            raise SspFormatError(f"{path}: archive has no SystemStructure.ssd")
        ssd = Path(dest) / "SystemStructure.ssd"
        extract_members(path, archive, [ssd_info], Path(dest))
        used = [info for name in referenced_sources(ssd)
                if (info := _member(archive, name)) is not None and not info.is_dir()]
        check_members(path, archive, [ssd_info, *used])  # the bound is on all of them
        extract_members(path, archive, used, Path(dest))
    return ssd


def referenced_sources(ssd: Path) -> list[str]:
    """Archive-relative names of the files an SSD references (``source`` attributes of
    components and parameter bindings, resolved against the SSD's folder); references
    that leave the folder or cannot be parsed are skipped."""
    from urllib.parse import unquote, urlparse

    from lxml import etree

    try:
        root = etree.fromstring(Path(ssd).read_bytes(),
                                etree.XMLParser(resolve_entities=False, no_network=True))
    except (OSError, etree.XMLSyntaxError):
        return []
    names: list[str] = []
    for element in root.iter():
        source = element.get("source") if isinstance(element.tag, str) else None
        if not source:
            continue
        parsed = urlparse(source)
        if parsed.scheme not in ("", "file") or parsed.netloc:
            continue
        relative = unquote(parsed.path)
        name = posixpath.normpath(relative) if relative else ""
        if not name or name.startswith(("/", "../")) or name in ("..", "."):
            continue
        if name not in names:
            names.append(name)
    return names


def read_fmu_description(fmu: Path, shown: str | None = None):  # noqa: ANN201 - fmpy type
    """fmpy's ``read_model_description(validate=True)`` of FMU ``fmu``, made safe.

    The ``modelDescription.xml`` member is checked (:func:`check_fmu`) and unpacked
    into a private file with a plain path and parsed from there: fmpy parsing it
    straight from the zip makes lxml encode the current folder's name, which fails when
    that name is not UTF-8. (A file, not a folder: removing a folder costs up to 3 ms
    on some file systems, and a run reads one description per component.) A schema
    violation names its first problem (fmpy's own message ends with a line break
    instead).

    Raises
    ------
    SspFormatError
        A broken member (see :func:`check_fmu`), no ``modelDescription.xml``, or a
        description fmpy rejects (the reason in one line).
    """
    name = shown or str(fmu)
    digest = file_digest(Path(fmu))  # once, for the check and the description
    if zipfile.is_zipfile(fmu):  # also loads a description the disk cache holds
        _check_by_digest(Path(fmu), name, digest)
    key = (digest, name)
    if _known(_DESCRIPTIONS, key):  # the same bytes read before: fmpy's object again
        return _DESCRIPTIONS[key]
    description = _parse_fmu_description(Path(fmu), name)
    _remember(_DESCRIPTIONS, key, description)
    cache.store(DESCRIPTIONS_KIND, _cache_key(digest), description)
    return description


def _cache_key(digest: str) -> str:
    """The disk cache's key of an FMU's description: its bytes, this platform and
    interpreter, the fmpy that parsed it."""
    import fmpy

    return f"{digest}-{cache.platform_tag()}-fmpy{fmpy.__version__}"


def _parse_fmu_description(fmu: Path, name: str):  # noqa: ANN202 - fmpy type
    """:func:`read_fmu_description`'s reading, on every call."""
    from fmpy.model_description import ValidationError, read_model_description

    xml = private_tempfile("orchestrate_md_", ".xml")
    try:
        with open_archive(Path(fmu), "FMU", name) as archive:
            info = _member(archive, "modelDescription.xml")
            if info is None:
                raise SspFormatError(f"{name}: has no modelDescription.xml")
            xml.write_bytes(read_member(name, archive, info))
        try:
            return read_model_description(str(xml), validate=True)
        except ValidationError as err:
            problems = list(err.problems) or ["no detail given"]
            more = f" (+{len(problems) - 1} more)" if len(problems) > 1 else ""
            raise SspFormatError(f"modelDescription.xml is invalid: {problems[0]}{more}"
                                 ) from None
    finally:
        xml.unlink(missing_ok=True)
