"""Exact answers for the archive checks of ``orchestrator.ssp.archive`` that the end-to-end
tests of ``test_archives.py`` leave loose (found by mutation testing). Small zip files
are built in memory or in ``tmp_path``; no FMU is built."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import pytest

from orchestrator.errors import SspFormatError
from orchestrator.ssp import archive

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
