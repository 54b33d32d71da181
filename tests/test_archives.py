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
from orchestrator.ssp import archive as archive_module
from orchestrator.ssp.reader import open_ssp
from tests.ssp_helpers import build_test_fmus, component, connection, write_ssd, write_ssv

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
