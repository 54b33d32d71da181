"""Hostile archives: zip bombs, too many members, corrupt streams, encryption, Deflate64,
unsafe member names, sources outside the archive. Each is an input error (exit 2) naming
the archive and the member, and only the members a run uses are unpacked."""

from __future__ import annotations

import shutil
import struct
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orchestrator.errors import SspFormatError
from orchestrator.run import check, run_ssp
from orchestrator.settings import RunSettings
from orchestrator.ssp import archive
from orchestrator.ssp import archive as archive_module
from orchestrator.ssp.reader import open_ssp
from tests.support.ssp_helpers import build_test_fmus, component, connection, write_ssd, write_ssv

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return build_test_fmus(tmp_path_factory.mktemp("fmus"))


def _system(folder: Path, fmus: dict[str, Path], gain_source: str = "resources/CoGain.fmu"
            ) -> Path:
    """ramp -> gain with gain.k from set.ssv; returns the folder."""
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    for name in ("CoRamp", "CoGain"):
        shutil.copy(fmus[name], folder / "resources" / f"{name}.fmu")
    write_ssv(folder / "set.ssv", {"gain.k": 2.0})
    bindings = ('<ssd:ParameterBindings><ssd:ParameterBinding source="set.ssv"/>'
                "</ssd:ParameterBindings>")
    gain = component("gain", "CoGain").replace('source="resources/CoGain.fmu"',
                                              f'source="{gain_source}"')
    write_ssd(folder, [component("ramp", "CoRamp"), gain], [connection("ramp.y", "gain.u")],
              system_bindings=bindings, step_size=0.1)
    return folder


def _pack(folder: Path, target: Path, extra: dict[str, bytes] | None = None) -> Path:
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as packed:
        for path in sorted(folder.rglob("*")):
            if path.is_file():
                packed.write(path, path.relative_to(folder).as_posix())
        for name, data in (extra or {}).items():
            packed.writestr(name, data)
    return target


def _headers(data: bytes, member: str) -> tuple[int, int]:
    """Offsets of the local and central headers of ``member`` in zip bytes."""
    central = data.index(b"PK\x01\x02")
    name = member.encode()
    while True:
        length = struct.unpack_from("<H", data, central + 28)[0]
        if data[central + 46:central + 46 + length] == name:
            local = struct.unpack_from("<I", data, central + 42)[0]
            return local, central
        extra, comment = struct.unpack_from("<HH", data, central + 30)
        central += 46 + length + extra + comment


def _patch(path: Path, member: str, *, method: int | None = None, flags: int | None = None,
           size: int | None = None, corrupt: bool = False) -> Path:
    """Rewrite the headers of ``member`` in the zip at ``path`` (both copies)."""
    data = bytearray(path.read_bytes())
    local, central = _headers(bytes(data), member)
    if method is not None:
        struct.pack_into("<H", data, local + 8, method)
        struct.pack_into("<H", data, central + 10, method)
    if flags is not None:
        struct.pack_into("<H", data, local + 6, flags)
        struct.pack_into("<H", data, central + 8, flags)
    if size is not None:
        struct.pack_into("<I", data, local + 22, size)
        struct.pack_into("<I", data, central + 24, size)
    if corrupt:
        name_length, extra_length = struct.unpack_from("<HH", data, local + 26)
        start = local + 30 + name_length + extra_length
        compressed = struct.unpack_from("<I", data, central + 20)[0]
        for offset in range(start + compressed // 3, start + compressed // 3 + 16):
            data[offset] ^= 0x5A
    path.write_bytes(bytes(data))
    return path


def _rewrite_fmu(source: Path, target: Path, rename: dict[str, str] | None = None,
                 extra: dict[str, bytes] | None = None) -> Path:
    """Copy FMU ``source`` to ``target`` with members renamed or added."""
    with zipfile.ZipFile(source) as old, zipfile.ZipFile(target, "w",
                                                         zipfile.ZIP_DEFLATED) as new:
        for info in old.infolist():
            name = (rename or {}).get(info.filename, info.filename)
            new.writestr(name, old.read(info))
        for name, data in (extra or {}).items():
            new.writestr(name, data)
    return target


# -- the .ssp archive --------------------------------------------------------------------

def test_only_the_members_used_are_unpacked(tmp_path: Path, fmus) -> None:
    folder = _system(tmp_path / "sys", fmus)
    unused = {"resources/unused.bin": bytes(20 << 20), "docs/readme.txt": b"hello"}
    packed = _pack(folder, tmp_path / "sys.ssp", unused)
    with open_ssp(packed) as desc:
        root = desc.ssd_path.parent
        unpacked = sorted(p.relative_to(root).as_posix() for p in root.rglob("*")
                          if p.is_file())
    assert unpacked == ["SystemStructure.ssd", "resources/CoGain.fmu",
                        "resources/CoRamp.fmu", "set.ssv"]


def test_member_declaring_more_than_the_bound_is_refused_before_unpacking(
        tmp_path: Path, fmus) -> None:
    # 4 GiB declared by a 1-byte stored member: refused from the header, nothing read.
    folder = _system(tmp_path / "sys", fmus, gain_source="resources/Bomb.fmu")
    packed = _pack(folder, tmp_path / "bomb.ssp")
    with zipfile.ZipFile(packed, "a", zipfile.ZIP_STORED) as zf:
        zf.writestr("resources/Bomb.fmu", b"x")
    _patch(packed, "resources/Bomb.fmu", size=0xFFFFFFF0)
    with pytest.raises(SspFormatError, match=r"bomb\.ssp: member 'resources/Bomb\.fmu'.*"
                                             r"more than 1073741824 bytes"):
        check(packed)


def test_members_used_unpacking_beyond_the_bound_are_refused(tmp_path: Path, fmus,
                                                             monkeypatch) -> None:
    folder = _system(tmp_path / "sys", fmus)
    packed = _pack(folder, tmp_path / "sys.ssp")
    used = sum(i.file_size for i in zipfile.ZipFile(packed).infolist())
    monkeypatch.setattr(archive_module, "MAX_UNPACKED_BYTES", used - 1)
    with pytest.raises(SspFormatError, match=r"sys\.ssp: member '.*': the members used "
                                             r"unpack to more than"):
        check(packed)
    monkeypatch.setattr(archive_module, "MAX_UNPACKED_BYTES", used)
    check(packed)  # exactly at the bound: accepted


def test_too_many_members_are_refused(tmp_path: Path) -> None:
    packed = tmp_path / "many.ssp"
    with zipfile.ZipFile(packed, "w") as zf:
        for index in range(archive_module.MAX_MEMBERS + 1):
            zf.writestr(f"m/{index}", b"")
    with pytest.raises(SspFormatError, match=r"many\.ssp: 10001 members, more than the 10000"):
        check(packed)


@pytest.mark.parametrize(("patch", "message"), [
    ({"corrupt": True}, r"member 'SystemStructure\.ssd' cannot be unpacked"),
    ({"flags": 0x1}, r"member 'SystemStructure\.ssd' is encrypted"),
    ({"method": 9}, r"member 'SystemStructure\.ssd' uses compression method 9 \(Deflate64\)"),
])
def test_broken_ssd_member_is_named(tmp_path: Path, fmus, patch, message) -> None:
    packed = _pack(_system(tmp_path / "sys", fmus), tmp_path / "sys.ssp")
    _patch(packed, "SystemStructure.ssd", **patch)
    with pytest.raises(SspFormatError, match=r"sys\.ssp: " + message):
        check(packed)


# -- the FMUs ----------------------------------------------------------------------------

@pytest.mark.parametrize(("change", "message"), [
    ({"corrupt": "modelDescription.xml"}, r"member 'modelDescription\.xml' cannot be unpacked"),
    ({"flags": "modelDescription.xml"}, r"member 'modelDescription\.xml' is encrypted"),
    ({"method": "resources/CoGain.py"},
     r"member 'resources/CoGain\.py' uses compression method 9 \(Deflate64\)"),
    ({"rename": "resources\\CoGain.py"}, r"member 'resources\\CoGain\.py' has a backslash"),
    ({"rename": "/resources/CoGain.py"}, r"member '/resources/CoGain\.py' has an absolute"),
    ({"rename": "resources/../../CoGain.py"},
     r"member 'resources/\.\./\.\./CoGain\.py' escapes the archive"),
])
def test_broken_fmu_member_is_named(tmp_path: Path, fmus, change, message) -> None:
    folder = _system(tmp_path / "sys", fmus)
    fmu = folder / "resources" / "CoGain.fmu"
    kind, member = next(iter(change.items()))
    if kind == "rename":
        _rewrite_fmu(fmus["CoGain"], fmu, extra={member: b"x = 1\n"})
    elif kind == "corrupt":
        _patch(fmu, member, corrupt=True)
    elif kind == "flags":
        _patch(fmu, member, flags=0x1)
    else:
        _patch(fmu, member, method=9)
    with pytest.raises(SspFormatError, match=r"CoGain\.fmu: " + message):
        check(folder)
    packed = _pack(folder, tmp_path / "sys.ssp")  # the same FMU inside an archive
    with pytest.raises(SspFormatError, match=r"sys\.ssp:resources/CoGain\.fmu: " + message):
        check(packed)


def test_corrupt_binary_of_an_fmu_is_named_when_the_run_unpacks_it(tmp_path: Path,
                                                                   fmus) -> None:
    import fmpy

    folder = _system(tmp_path / "sys", fmus)
    fmu = folder / "resources" / "CoGain.fmu"
    _patch(fmu, f"binaries/{fmpy.platform}/CoGain.so", corrupt=True)
    check(folder)  # the binary is not read by the static checks
    with pytest.raises(SspFormatError, match=rf"CoGain\.fmu: member 'binaries/{fmpy.platform}"
                                             r"/CoGain\.so' cannot be unpacked"):
        run_ssp(folder, RunSettings(stop_time=0.2))


def test_fmu_unpacks_only_description_binaries_of_this_platform_and_resources(
        tmp_path: Path, fmus) -> None:
    import fmpy

    fmu = _rewrite_fmu(fmus["CoGain"], tmp_path / "CoGain.fmu",
                       extra={"binaries/other64/CoGain.so": bytes(1000),
                              "documentation/big.txt": bytes(1000),
                              "sources/model.c": b"int x;"})
    archive_module.extract_fmu(fmu, tmp_path / "out")
    unpacked = {p.relative_to(tmp_path / "out").parts[0]
                for p in (tmp_path / "out").rglob("*") if p.is_file()}
    assert unpacked == {"modelDescription.xml", "binaries", "resources"}
    assert [p.name for p in (tmp_path / "out" / "binaries").iterdir()] == [fmpy.platform]


# -- sources outside the package ---------------------------------------------------------

def test_source_outside_the_folder_is_refused_unless_allowed(tmp_path: Path, fmus) -> None:
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    shutil.copy(fmus["CoGain"], outside / "CoGain.fmu")
    folder = _system(tmp_path / "sys", fmus, gain_source="../elsewhere/CoGain.fmu")
    with pytest.raises(SspFormatError, match=r"source '\.\./elsewhere/CoGain\.fmu' points "
                                             r"outside the SSP folder; pass "
                                             r"--allow-outside-sources"):
        check(folder)
    system = check(folder, RunSettings(allow_outside_sources=True))
    assert system.components["gain"].fmu == folder / "../elsewhere/CoGain.fmu"


def test_source_outside_the_archive_is_refused_unless_allowed(tmp_path: Path, fmus) -> None:
    shutil.copy(fmus["CoGain"], tmp_path / "CoGain.fmu")  # beside the archive
    folder = _system(tmp_path / "sys", fmus, gain_source="../CoGain.fmu")
    packed = _pack(folder, tmp_path / "sys.ssp")
    with pytest.raises(SspFormatError, match=r"^sys\.ssp:SystemStructure\.ssd:\d+: source "
                                             r"'\.\./CoGain\.fmu' points outside the archive"):
        check(packed)
    system = check(packed, RunSettings(allow_outside_sources=True))
    # Resolved against the archive's folder, not the temporary one it was unpacked into.
    assert system.components["gain"].fmu.resolve() == (tmp_path / "CoGain.fmu").resolve()


def test_absolute_source_is_refused_unless_allowed(tmp_path: Path, fmus) -> None:
    folder = _system(tmp_path / "sys", fmus, gain_source=fmus["CoGain"].as_uri())
    with pytest.raises(SspFormatError, match="points outside the SSP folder"):
        check(folder)
    assert check(folder, RunSettings(allow_outside_sources=True)).components["gain"].fmu \
        == fmus["CoGain"]


# -- the command line: exit 2, one line, no traceback ------------------------------------

@pytest.mark.parametrize("patch", [{"method": 9}, {"corrupt": True}])
def test_cli_reports_a_broken_archive_in_one_line(tmp_path: Path, fmus, patch) -> None:
    packed = _pack(_system(tmp_path / "sys", fmus), tmp_path / "sys.ssp")
    _patch(packed, "resources/CoGain.fmu", **patch)
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "validate", str(packed)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert f"{packed}: member 'resources/CoGain.fmu'" in lines[0]


@settings(max_examples=200, deadline=None)
@given(name=st.lists(st.sampled_from(["a", "b", "/", "\\", ".", "..", ":", "C", "é", " "]),
                     min_size=1, max_size=12).map("".join))
def test_no_member_name_unpacks_outside_the_destination(name: str) -> None:
    # Whatever the name, a member is refused with a one-line error or lands inside dest.
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        dest = base / "dest"
        dest.mkdir()
        packed = base / "x.zip"
        with zipfile.ZipFile(packed, "w") as zf:
            zf.writestr(name, b"payload")
        with zipfile.ZipFile(packed) as zf:
            try:
                archive_module.extract_members(packed, zf, zf.infolist(), dest)
            except SspFormatError as err:
                assert "\n" not in str(err) and f"{packed}: member " in str(err)
        assert sorted(p.name for p in base.iterdir()) == ["dest", "x.zip"]
        for path in dest.rglob("*"):
            assert path.resolve().is_relative_to(dest.resolve())


# == Exact answers for the archive checks, on small zip files =====================================
# Exact answers for the archive checks of ``orchestrator.ssp.archive`` that the end-to-end
# tests above leave loose (found by mutation testing). Small zip files
# are built in memory or in ``tmp_path``; no FMU is built.


SSD_HEAD = ('<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/'
            'SystemStructureDescription" name="s" version="1.0"><ssd:System name="s">')
SSD_TAIL = "</ssd:System></ssd:SystemStructureDescription>"


def _info(name: str, *, flags: int = 0, method: int = zipfile.ZIP_STORED,
          size: int = 0) -> zipfile.ZipInfo:
    info = zipfile.ZipInfo("placeholder")
    info.filename = name  # as read from a central directory (ZipInfo cuts at a NUL)
    info.flag_bits = flags
    info.compress_type = method
    info.file_size = size
    return info


def _zip(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return path


@pytest.mark.parametrize(("name", "problem"), [
    ("a\\b", "has a backslash in its name (zip names use '/')"),
    ("a\x00b", "has a NUL byte in its name"),
    ("/a", "has an absolute path"),
    ("C:a", "has an absolute path"),
    ("z:/a", "has an absolute path"),
    ("a/../b", "escapes the archive ('..' in its path)"),
    ("..", "escapes the archive ('..' in its path)"),
])
def test_member_problem_of_each_unsafe_name(name: str, problem: str) -> None:
    assert archive.member_problem(_info(name)) == problem


@pytest.mark.parametrize("name", ["a/b.txt", "a..b", "x/..b/c", "1:a", "resources/", "aC:"])
def test_member_problem_accepts_a_plain_name(name: str) -> None:
    assert archive.member_problem(_info(name)) is None


@pytest.mark.parametrize(("method", "flags", "problem"), [
    (zipfile.ZIP_STORED, 0x1, "is encrypted"),
    (zipfile.ZIP_STORED, 0x3, "is encrypted"),
    (9, 0, "uses compression method 9 (Deflate64), which is not supported"),
    (6, 0, "uses compression method 6 (implode), which is not supported"),
    (93, 0, "uses compression method 93 (zstd), which is not supported"),
    (99, 0, "uses compression method 99 (AES (WinZip)), which is not supported"),
    (42, 0, "uses compression method 42 (unknown), which is not supported"),
    (zipfile.ZIP_STORED, 0x2, None), (zipfile.ZIP_DEFLATED, 0, None),
    (zipfile.ZIP_BZIP2, 0, None), (zipfile.ZIP_LZMA, 0, None),
])
def test_member_problem_of_encryption_and_compression(method: int, flags: int,
                                                      problem: str | None) -> None:
    assert archive.member_problem(_info("a", flags=flags, method=method)) == problem


def test_check_members_bounds_the_running_total(monkeypatch) -> None:
    monkeypatch.setattr(archive, "MAX_UNPACKED_BYTES", 10)
    members = [_info("a", size=4), _info("b", size=6)]
    assert archive.check_members("x.ssp", None, iter(members)) == members  # exactly 10
    with pytest.raises(SspFormatError) as caught:
        archive.check_members("x.ssp", None, [*members, _info("c", size=1)])
    assert str(caught.value) == ("x.ssp: member 'c': the members used unpack to more than 10 "
                                 "bytes (a zip bomb?); refused")
    with pytest.raises(SspFormatError) as caught:
        archive.check_members("x.ssp", None, [_info("ok"), _info("a\\b")])
    assert str(caught.value) == ("x.ssp: member 'a\\b' has a backslash in its name (zip names "
                                 "use '/')")


def test_open_archive_names_what_it_is_and_counts_members(tmp_path: Path,
                                                          monkeypatch) -> None:
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"not a zip")
    with pytest.raises(SspFormatError, match=r"^shown\.fmu: not a readable FMU: "):
        archive.open_archive(bad, "FMU", "shown.fmu")
    with pytest.raises(SspFormatError, match=rf"^{bad}: not a readable archive: "):
        archive.open_archive(bad)
    packed = _zip(tmp_path / "three.zip", {"a": b"", "b": b"", "c": b""})
    monkeypatch.setattr(archive, "MAX_MEMBERS", 2)
    with pytest.raises(SspFormatError) as caught:
        archive.open_archive(packed, "SSP archive")
    assert str(caught.value) == f"{packed}: 3 members, more than the 2 an SSP archive may hold"
    monkeypatch.setattr(archive, "MAX_MEMBERS", 3)
    with archive.open_archive(packed) as opened:  # exactly at the bound
        assert [i.filename for i in opened.infolist()] == ["a", "b", "c"]


def test_read_member_returns_the_bytes_and_names_a_corrupt_one(tmp_path: Path) -> None:
    text = b"".join(b"<a n='%d'/>" % i for i in range(400))
    packed = _zip(tmp_path / "x.zip", {"m.xml": text})
    with zipfile.ZipFile(packed) as zf:
        assert archive.read_member("x.zip", zf, zf.getinfo("m.xml")) == text
        compressed = zf.getinfo("m.xml").compress_size
    data = bytearray(packed.read_bytes())
    start = 30 + len("m.xml")  # the local header, then the deflate stream
    for offset in range(start + compressed // 3, start + compressed // 3 + 16):
        data[offset] ^= 0x5A
    packed.write_bytes(bytes(data))
    expected = ("x.zip: member 'm.xml' cannot be unpacked: corrupt compressed data (Error -3 "
                "while decompressing data: invalid distance too far back)")
    with zipfile.ZipFile(packed) as zf, pytest.raises(SspFormatError) as caught:
        archive.read_member("x.zip", zf, zf.getinfo("m.xml"))
    assert str(caught.value) == expected
    with zipfile.ZipFile(packed) as zf, pytest.raises(SspFormatError) as caught:
        archive.extract_members("x.zip", zf, zf.infolist(), tmp_path / "out")
    assert str(caught.value) == expected


def test_read_and_extract_name_the_archive_of_a_refused_member(tmp_path: Path) -> None:
    packed = _zip(tmp_path / "x.zip", {"a\\b": b""})
    with zipfile.ZipFile(packed) as zf:
        with pytest.raises(SspFormatError, match=r"^shown\.zip: member 'a\\b' has a backslash"):
            archive.read_member("shown.zip", zf, zf.infolist()[0])
        with pytest.raises(SspFormatError, match=r"^shown\.zip: member 'a\\b' has a backslash"):
            archive.extract_members("shown.zip", zf, zf.infolist(), tmp_path / "out")


def test_reason_of_an_error_is_one_line_and_never_empty() -> None:
    import zlib

    assert archive._reason(ValueError("a\n  b")) == "a b"
    assert archive._reason(EOFError()) == "EOFError"
    assert archive._reason(zlib.error("bad code")) == "corrupt compressed data (bad code)"


def test_extract_members_makes_folders_and_writes_files(tmp_path: Path) -> None:
    packed = _zip(tmp_path / "x.zip", {"d/": b"", "a/b/c.txt": b"abc", "top": b"t",
                                       "a/": b""})  # a folder made already by a file
    dest = tmp_path / "out"
    with zipfile.ZipFile(packed) as zf:
        archive.extract_members(packed, zf, zf.infolist(), dest)
    assert (dest / "d").is_dir()
    assert (dest / "a" / "b" / "c.txt").read_bytes() == b"abc"
    assert (dest / "top").read_bytes() == b"t"


def test_extract_members_names_a_folder_it_cannot_write(tmp_path: Path) -> None:
    packed = _zip(tmp_path / "x.zip", {"f": b"abc"})
    dest = tmp_path / "out"
    (dest / "f").mkdir(parents=True)  # the target name is taken by a folder
    with zipfile.ZipFile(packed) as zf, pytest.raises(SspFormatError) as caught:
        archive.extract_members("x.zip", zf, zf.infolist(), dest)
    assert str(caught.value) == f"x.zip: member 'f' cannot be written to {dest}: Is a directory"


def test_fmu_members_of_a_given_platform(tmp_path: Path) -> None:
    packed = _zip(tmp_path / "x.fmu", {
        "modelDescription.xml": b"", "binaries/linux64/a.so": b"", "binaries/linux64x/b": b"",
        "binaries/win64/a.dll": b"", "resources/r": b"", "documentation/d": b"",
        "sub/modelDescription.xml": b"", "xresources/r": b""})
    with zipfile.ZipFile(packed) as zf:
        names = [i.filename for i in archive.fmu_members(zf, "linux64")]
        default = [i.filename for i in archive.fmu_members(zf)]
    assert names == ["modelDescription.xml", "binaries/linux64/a.so", "resources/r"]
    import fmpy

    with zipfile.ZipFile(packed) as zf:  # the default is fmpy's platform
        assert default == [i.filename for i in archive.fmu_members(zf, fmpy.platform)]


def test_check_fmu_refuses_an_unused_bad_name_and_skips_a_non_zip(tmp_path: Path) -> None:
    not_zip = tmp_path / "plain.fmu"
    not_zip.write_bytes(b"text")
    assert archive.check_fmu(not_zip) is None  # left to the FMU loader
    packed = _zip(tmp_path / "x.fmu", {"modelDescription.xml": b"<a/>",
                                       "documentation/a\\b": b""})
    with pytest.raises(SspFormatError) as caught:
        archive.check_fmu(packed, "shown.fmu")
    assert str(caught.value) == ("shown.fmu: member 'documentation/a\\b' has a backslash in "
                                 "its name (zip names use '/')")
    with pytest.raises(SspFormatError, match=rf"^{packed}: member "):
        archive.check_fmu(packed)
    fine = _zip(tmp_path / "y.fmu", {"resources/r": b""})
    assert archive.check_fmu(fine) is None  # no description: fmpy reports it


def test_extract_ssp_unpacks_the_ssd_and_its_references_only(tmp_path: Path) -> None:
    ssd = (SSD_HEAD + '<ssd:Elements><ssd:Component name="a" source="resources/a.fmu"/>'
           '<ssd:Component name="b" source="missing.fmu"/>'
           '<ssd:Component name="c" source="resources/"/></ssd:Elements>'
           '<ssd:ParameterBindings><ssd:ParameterBinding source="p.ssv"/>'
           "</ssd:ParameterBindings>" + SSD_TAIL)
    packed = _zip(tmp_path / "s.ssp", {"SystemStructure.ssd": ssd.encode(),
                                       "resources/": b"", "resources/a.fmu": b"fmu",
                                       "p.ssv": b"ssv", "unused.txt": b"u"})
    dest = tmp_path / "out"
    assert archive.extract_ssp(packed, dest) == dest / "SystemStructure.ssd"
    unpacked = sorted(p.relative_to(dest).as_posix() for p in dest.rglob("*"))
    assert unpacked == ["SystemStructure.ssd", "p.ssv", "resources", "resources/a.fmu"]
    assert (dest / "resources" / "a.fmu").read_bytes() == b"fmu"


def test_extract_ssp_refuses_a_bad_name_and_a_missing_ssd(tmp_path: Path) -> None:
    no_ssd = _zip(tmp_path / "n.ssp", {"other.ssd": b""})
    with pytest.raises(SspFormatError) as caught:
        archive.extract_ssp(no_ssd, tmp_path / "o1")
    assert str(caught.value) == f"{no_ssd}: archive has no SystemStructure.ssd"
    bad = _zip(tmp_path / "b.ssp", {"SystemStructure.ssd": b"", "x/../../y": b""})
    with pytest.raises(SspFormatError) as caught:
        archive.extract_ssp(bad, tmp_path / "o2")
    assert str(caught.value) == f"{bad}: member 'x/../../y' escapes the archive ('..' in its path)"
    assert not (tmp_path / "o2").exists()


def test_extract_ssp_bounds_the_ssd_with_its_references(tmp_path: Path, monkeypatch) -> None:
    ssd = (SSD_HEAD + '<ssd:Elements><ssd:Component name="a" source="a.fmu"/></ssd:Elements>'
           + SSD_TAIL).encode()
    packed = _zip(tmp_path / "s.ssp", {"SystemStructure.ssd": ssd, "a.fmu": bytes(10)})
    monkeypatch.setattr(archive, "MAX_UNPACKED_BYTES", len(ssd) + 9)
    with pytest.raises(SspFormatError, match=r"member 'a\.fmu': the members used unpack to "):
        archive.extract_ssp(packed, tmp_path / "out")
    assert not (tmp_path / "out" / "a.fmu").exists()  # checked before a byte of it


@pytest.mark.parametrize(("source", "names"), [
    ("a.fmu", ["a.fmu"]), ("./r/../a.fmu", ["a.fmu"]), ("file:a%20b.fmu", ["a b.fmu"]),
    ("r//a.fmu", ["r/a.fmu"]),
    ("../a.fmu", []), ("/abs/a.fmu", []), ("file:///abs/a.fmu", []), ("file://host/a.fmu", []),
    ("http://h/a.fmu", []), ("urn:a.fmu", []), ("data:a.fmu", []), ("..", []), (".", []),
    ("r/..", []), ("", []), ("file:", []), ("#frag", []),
])
def test_referenced_sources_keeps_names_inside_the_folder(tmp_path: Path, source: str,
                                                          names: list[str]) -> None:
    ssd = tmp_path / "SystemStructure.ssd"
    ssd.write_text(SSD_HEAD + f'<ssd:Elements><ssd:Component name="a" source="{source}"/>'
                   '<ssd:Component name="b" source="b.fmu"/>'
                   f'<ssd:Component name="c" source="{source}"/></ssd:Elements>' + SSD_TAIL)
    assert archive.referenced_sources(ssd) == [*names, "b.fmu"]


def test_referenced_sources_of_an_unreadable_ssd_is_empty(tmp_path: Path) -> None:
    broken = tmp_path / "broken.ssd"
    broken.write_text("<not closed")
    assert archive.referenced_sources(broken) == []
    assert archive.referenced_sources(tmp_path / "missing.ssd") == []
    commented = tmp_path / "c.ssd"
    commented.write_text(SSD_HEAD + '<!-- source="x" --><?pi x?>' + SSD_TAIL)
    assert archive.referenced_sources(commented) == []


def test_read_fmu_description_without_a_description(tmp_path: Path) -> None:
    packed = _zip(tmp_path / "x.fmu", {"resources/r": b""})
    with pytest.raises(SspFormatError) as caught:
        archive.read_fmu_description(packed, "shown.fmu")
    assert str(caught.value) == "shown.fmu: has no modelDescription.xml"


def test_read_fmu_description_names_the_first_schema_problem(tmp_path: Path) -> None:
    bad = _zip(tmp_path / "x.fmu", {"modelDescription.xml":
                                    b'<fmiModelDescription fmiVersion="2.0"/>'})
    with pytest.raises(SspFormatError) as caught:
        archive.read_fmu_description(bad)
    message = str(caught.value)
    assert message.startswith("modelDescription.xml is invalid: ")
    assert "\n" not in message


def test_private_tempdir_falls_back_when_no_base_is_usable(monkeypatch) -> None:
    monkeypatch.setattr(archive, "is_plain_path", lambda path: False)
    made = archive.private_tempdir("t_")
    try:
        assert made.is_dir() and made.name.startswith("t_")
    finally:
        shutil.rmtree(made)  # it holds its owner marker


def test_private_tempdir_skips_a_base_it_cannot_use(tmp_path: Path, monkeypatch) -> None:
    import tempfile

    first = tmp_path / "first"
    first.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(first))
    real_mkdtemp = tempfile.mkdtemp

    def refuse_first(prefix: str, dir: str | None = None) -> str:  # noqa: A002
        if dir == str(first):
            raise OSError(28, "No space left on device")
        return real_mkdtemp(prefix=prefix, dir=dir)

    monkeypatch.setattr(archive.tempfile, "mkdtemp", refuse_first)
    made = archive.private_tempdir("t_")
    assert made.parent == Path("/tmp") and made.name.startswith("t_")
    shutil.rmtree(made)


def test_each_reader_names_the_kind_of_archive(tmp_path: Path, monkeypatch) -> None:
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(SspFormatError, match=rf"^{bad}: not a readable FMU: "):
        archive.extract_fmu(bad, tmp_path / "o1")
    with pytest.raises(SspFormatError, match=rf"^{bad}: not a readable SSP archive: "):
        archive.extract_ssp(bad, tmp_path / "o2")
    packed = _zip(tmp_path / "x.fmu", {"modelDescription.xml": b"<a/>", "resources/r": b"r"})
    monkeypatch.setattr(archive, "MAX_MEMBERS", 1)
    with pytest.raises(SspFormatError) as caught:
        archive.check_fmu(packed, "shown.fmu")
    assert str(caught.value) == "shown.fmu: 2 members, more than the 1 an FMU may hold"


def test_check_fmu_bounds_the_members_used_under_its_shown_name(tmp_path: Path,
                                                                monkeypatch) -> None:
    packed = _zip(tmp_path / "x.fmu", {"modelDescription.xml": b"<a/>", "resources/r": b"rr"})
    monkeypatch.setattr(archive, "MAX_UNPACKED_BYTES", 5)
    with pytest.raises(SspFormatError) as caught:
        archive.check_fmu(packed, "shown.fmu")
    assert str(caught.value) == ("shown.fmu: member 'resources/r': the members used unpack to "
                                 "more than 5 bytes (a zip bomb?); refused")


def test_extract_ssp_names_the_archive_of_a_corrupt_reference(tmp_path: Path) -> None:
    ssd = (SSD_HEAD + '<ssd:Elements><ssd:Component name="a" source="a.fmu"/></ssd:Elements>'
           + SSD_TAIL).encode()
    body = b"".join(b"<a n='%d'/>" % i for i in range(400))
    packed = _zip(tmp_path / "s.ssp", {"a.fmu": body, "SystemStructure.ssd": ssd})
    with zipfile.ZipFile(packed) as zf:
        compressed = zf.getinfo("a.fmu").compress_size
    data = bytearray(packed.read_bytes())
    start = 30 + len("a.fmu")  # the first member's local header, then its stream
    for offset in range(start + compressed // 3, start + compressed // 3 + 16):
        data[offset] ^= 0x5A
    packed.write_bytes(bytes(data))
    with pytest.raises(SspFormatError, match=rf"^{packed}: member 'a\.fmu' cannot be unpacked"):
        archive.extract_ssp(packed, tmp_path / "out")


def test_read_fmu_description_counts_the_other_problems_and_cleans_up(tmp_path: Path) -> None:
    import tempfile

    def fmu(name: str, description: bytes) -> Path:
        return _zip(tmp_path / name, {"modelDescription.xml": description})

    before = set(Path(tempfile.gettempdir()).glob("orchestrate_md_*"))
    three = fmu("three.fmu", b'<fmiModelDescription fmiVersion="2.0"/>')
    with pytest.raises(SspFormatError) as caught:
        archive.read_fmu_description(three)
    assert str(caught.value) == (
        "modelDescription.xml is invalid: ERROR (line 1, column 0): Element "
        "'fmiModelDescription': The attribute 'modelName' is required but missing. (+2 more)")
    one = fmu("one.fmu", b'<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g">'
              b'<CoSimulation modelIdentifier="m"/><ModelVariables/><ModelStructure/>'
              b"</fmiModelDescription>")
    with pytest.raises(SspFormatError) as caught:
        archive.read_fmu_description(one)
    assert str(caught.value) == (
        "modelDescription.xml is invalid: ERROR (line 1, column 0): Element 'ModelVariables': "
        "Missing child element(s). Expected is ( ScalarVariable ).")
    assert set(Path(tempfile.gettempdir()).glob("orchestrate_md_*")) == before
    bad_name = _zip(tmp_path / "bad.fmu", {"modelDescription.xml": b"<a/>", "x\\y": b""})
    with pytest.raises(SspFormatError, match=rf"^{bad_name}: member 'x\\y' has a backslash"):
        archive.read_fmu_description(bad_name)
    with pytest.raises(SspFormatError, match=r"^shown\.fmu: member 'x\\y' has a backslash"):
        archive.read_fmu_description(bad_name, "shown.fmu")
