"""An FMU is checked and its model description parsed once per process for the same
bytes (:data:`orchestrator.ssp.archive.KNOWN_FMUS`): arm2 instantiates one drive FMU
three times, and a sweep worker runs one archive many times. Across processes the
per-user disk cache (:mod:`orchestrator.cache`) holds the parsed description. Other
bytes are read anew; a broken FMU is reported every time."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import fmpy.model_description
import pytest

from orchestrator import cache
from orchestrator.errors import SspFormatError
from orchestrator.run import assemble_checked
from orchestrator.settings import RunSettings
from orchestrator.ssp import archive
from orchestrator.ssp.reader import open_ssp

pytestmark = pytest.mark.integration


@pytest.fixture()
def parses(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> list[str]:
    """The files fmpy parses a model description from, in order (memo emptied, the
    disk cache a fresh folder)."""
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.setattr(archive, "_CHECKED", type(archive._CHECKED)())
    monkeypatch.setattr(archive, "_DESCRIPTIONS", type(archive._DESCRIPTIONS)())
    seen: list[str] = []
    original = fmpy.model_description.read_model_description

    def counting(filename, *args, **kwargs):  # noqa: ANN001, ANN202 - fmpy's signature
        seen.append(str(filename))
        return original(filename, *args, **kwargs)

    monkeypatch.setattr(fmpy.model_description, "read_model_description", counting)
    return seen


def test_arm2_parses_each_distinct_fmu_once(arm2_ssp: Path, parses: list[str]) -> None:
    with open_ssp(arm2_ssp) as desc:
        system = assemble_checked(desc, RunSettings(stop_time=0.01))
        fmus = {component.fmu.name for component in system.components.values()}
    assert len(system.components) == 6 and len(fmus) == 4
    assert len(parses) == 4
    # The drives that share an FMU share its (unchanged) description object.
    drives = [c for c in system.components.values() if c.fmu.name == "JointMotorPrismatic.fmu"]
    assert len(drives) == 3 and all(d.model is drives[0].model for d in drives)
    with open_ssp(arm2_ssp) as desc:  # a second run of the same archive: nothing parsed
        assemble_checked(desc, RunSettings(stop_time=0.01))
    assert len(parses) == 4


def test_other_bytes_are_read_and_a_failure_is_not_kept(fmu_dir: Path, tmp_path: Path,
                                                        parses: list[str]) -> None:
    source = fmu_dir / "QuinticPlanner.fmu"
    copy = shutil.copy(source, tmp_path / "QuinticPlanner.fmu")
    first = archive.read_fmu_description(Path(copy), "QuinticPlanner.fmu")
    again = archive.read_fmu_description(source, "QuinticPlanner.fmu")  # same bytes, name
    assert again is first and len(parses) == 1
    # The same bytes under another name: from the disk cache, not parsed again.
    other = archive.read_fmu_description(source, "other.fmu")
    assert other.guid == first.guid and len(parses) == 1
    # Other bytes at the same path: read again.
    with zipfile.ZipFile(copy, "a") as changed:
        changed.writestr("documentation/note.txt", "changed")
    archive.read_fmu_description(Path(copy), "QuinticPlanner.fmu")
    assert len(parses) == 2
    broken = tmp_path / "broken.fmu"
    with zipfile.ZipFile(broken, "w") as bad:
        bad.writestr("modelDescription.xml", "<a/>")
        bad.writestr("x\\y", "")
    for _ in range(2):
        with pytest.raises(SspFormatError, match=r"member 'x\\y' has a backslash"):
            archive.read_fmu_description(broken)
    assert not any(key[1] == str(broken) for key in archive._CHECKED)


def test_the_memo_is_bounded(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(archive, "_CHECKED", type(archive._CHECKED)())
    monkeypatch.setattr(archive, "KNOWN_FMUS", 3)
    for index in range(5):
        fmu = tmp_path / f"m{index}.fmu"
        with zipfile.ZipFile(fmu, "w") as out:
            out.writestr("modelDescription.xml", f"<fmiModelDescription n='{index}'/>")
        archive.check_fmu(fmu)
    assert [name for _, name in archive._CHECKED] == [str(tmp_path / f"m{i}.fmu")
                                                      for i in (2, 3, 4)]


def _forget(monkeypatch: pytest.MonkeyPatch) -> None:
    """A new process, as far as the FMUs go: the in-process memo emptied."""
    monkeypatch.setattr(archive, "_CHECKED", type(archive._CHECKED)())
    monkeypatch.setattr(archive, "_DESCRIPTIONS", type(archive._DESCRIPTIONS)())


def test_a_new_process_loads_the_description_from_the_disk_cache(
        fmu_dir: Path, tmp_path: Path, parses: list[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    fmu = fmu_dir / "BodyTilt.fmu"
    first = archive.read_fmu_description(fmu, "BodyTilt.fmu")
    assert len(parses) == 1
    folder, entries, size = cache.usage()
    assert folder == tmp_path / "cache" and entries == 1 and size > 10_000
    _forget(monkeypatch)
    again = archive.read_fmu_description(fmu, "BodyTilt.fmu")
    assert len(parses) == 1  # no parse, no member check: the stored description
    assert [v.name for v in again.modelVariables] == [v.name for v in first.modelVariables]
    assert again.guid == first.guid
    # A broken entry (truncated by a crash, another version) is a miss, written anew.
    (entry,) = (tmp_path / "cache").glob("*/*.pickle")
    entry.write_bytes(entry.read_bytes()[:100])
    _forget(monkeypatch)
    archive.read_fmu_description(fmu, "BodyTilt.fmu")
    assert len(parses) == 2 and cache.load(archive.DESCRIPTIONS_KIND, entry.stem) is not None
    # Switched off: every new process parses.
    monkeypatch.setenv(cache.CACHE_ENV, "off")
    _forget(monkeypatch)
    archive.read_fmu_description(fmu, "BodyTilt.fmu")
    assert len(parses) == 3 and cache.usage() == (None, 0, 0)


def test_a_failed_write_leaves_the_run_alone(fmu_dir: Path, tmp_path: Path,
                                            parses: list[str],
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """A full disk (ENOSPC on the entry's file) skips the entry, nothing is left."""
    import errno

    def full(folder: Path) -> tuple[int, str]:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(cache, "_temporary_file", full)
    description = archive.read_fmu_description(fmu_dir / "QuinticPlanner.fmu", "Q.fmu")
    assert description.modelName == "QuinticPlanner" and len(parses) == 1
    assert list((tmp_path / "cache").rglob("*")) == [tmp_path / "cache" / "fmu-descriptions"]


def test_a_folder_others_may_write_to_is_not_used(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    shared = tmp_path / "shared"
    shared.mkdir()
    (shared / "kind").mkdir(mode=0o777)
    (shared / "kind").chmod(0o777)
    monkeypatch.setenv(cache.CACHE_ENV, str(shared))
    assert not cache.store("kind", "key", 1) and cache.load("kind", "key") is None
    assert cache.store("private", "key", 1) and cache.load("private", "key") == 1
    assert (shared / "private").stat().st_mode & 0o777 == 0o700
    # keys and kinds are plain names: no path can be smuggled in
    assert not cache.store("private", "../escape", 1) and not cache.store("../x", "k", 1)


def test_the_cache_is_bounded_oldest_first_and_clears(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path))
    for index in range(4):
        assert cache.store("kind", f"k{index}", b"x" * 1000)
        os.utime(tmp_path / "kind" / f"k{index}.pickle", (1000 + index, 1000 + index))
    cache.load("kind", "k0")  # used now: the newest
    assert cache.prune(tmp_path, limit=2500) == 2
    assert sorted(p.stem for p in (tmp_path / "kind").glob("*.pickle")) == ["k0", "k3"]
    _, entries, size = cache.usage()
    assert entries == 2 and size > 2000
    assert cache.clear() == (2, size)
    assert cache.usage() == (tmp_path, 0, 0)


def _hammer(folder: str, rounds: int) -> int:
    """Store and load one key ``rounds`` times (another process); the loads it saw."""
    import os as _os

    _os.environ[cache.CACHE_ENV] = folder
    seen = 0
    for _ in range(rounds):
        cache.store("kind", "shared", ("value", 123))
        value = cache.load("kind", "shared")
        assert value in (None, ("value", 123)), value  # whole or nothing, never torn
        seen += value is not None
    return seen


def test_concurrent_writers_of_one_key_leave_a_whole_entry(tmp_path: Path) -> None:
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=2) as pool:
        seen = list(pool.map(_hammer, [str(tmp_path)] * 4, [200] * 4))
    assert sum(seen) == 800  # each load came after its own store: always whole
    assert [p.name for p in (tmp_path / "kind").iterdir()] == ["shared.pickle"]


def test_the_cache_command_shows_and_clears(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    from orchestrator import cli

    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path))
    assert cache.store("kind", "one", b"x" * 5000)
    assert cli.main(["cache"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"cache: {tmp_path}: 1 entries, 0.005") and "at most 67.1 MB" in out
    assert cli.main(["cache", "--clear"]) == 0
    assert capsys.readouterr().out.startswith("cache: removed 1 entries (0.005")
    assert cache.usage() == (tmp_path, 0, 0)
    monkeypatch.setenv(cache.CACHE_ENV, "off")
    assert cli.main(["cache"]) == 0
    assert capsys.readouterr().out == ("cache: off (ORCHESTRATE_CACHE_DIR=off): 0 entries, "
                                       "0 MB (at most 67.1 MB)\n")


# -- found by mutation testing (python -m tools.mutation orchestrator/cache.py) ---------
def test_the_folder_is_chosen_from_the_environment(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.delenv(cache.CACHE_ENV, raising=False)
    assert cache.cache_folder() == tmp_path / "home" / ".cache" / "orchestrate"
    monkeypatch.setenv("XDG_CACHE_HOME", "  ")  # blank: as unset
    assert cache.cache_folder() == tmp_path / "home" / ".cache" / "orchestrate"
    monkeypatch.setenv("XDG_CACHE_HOME", f" {tmp_path / 'xdg'} ")
    assert cache.cache_folder() == tmp_path / "xdg" / "orchestrate"
    monkeypatch.setenv(cache.CACHE_ENV, " ")  # blank: as unset
    assert cache.cache_folder() == tmp_path / "xdg" / "orchestrate"
    monkeypatch.setenv(cache.CACHE_ENV, "~/mine")
    assert cache.cache_folder() == tmp_path / "home" / "mine"
    for off in ("off", " OFF ", "Off"):
        monkeypatch.setenv(cache.CACHE_ENV, off)
        assert cache.cache_folder() is None
        assert not cache.store("kind", "key", 1) and cache.load("kind", "key") is None
        assert cache.usage() == (None, 0, 0) and cache.clear() == (0, 0)


@pytest.mark.skipif(not hasattr(__import__("os"), "geteuid")
                    or __import__("os").geteuid() != 0,
                    reason="needs root to give a folder to another user")
def test_a_folder_of_another_user_is_not_used(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    import os

    theirs = tmp_path / "kind"
    theirs.mkdir(mode=0o700)
    os.chown(theirs, 4242, -1)
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path))
    assert not cache.store("kind", "key", 1) and cache.load("kind", "key") is None
    assert list(theirs.iterdir()) == []


def test_an_entry_of_another_format_or_key_is_a_miss(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    import pickle

    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path))
    assert cache.store("kind", "key", "value") and cache.load("kind", "key") == "value"
    entry = tmp_path / "kind" / "key.pickle"
    for payload in [("other-format", "key", "value"), (cache.FORMAT, "other", "value"),
                    [cache.FORMAT, "key", "value"], (cache.FORMAT, "key"),
                    (cache.FORMAT, "key", "value", "more"), "value"]:
        entry.write_bytes(pickle.dumps(payload))
        assert cache.load("kind", "key") is None, payload
    # ... and written anew by the next store
    assert cache.store("kind", "key", "value") and cache.load("kind", "key") == "value"


def test_a_failed_write_leaves_no_temporary_file(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path))
    assert cache.store("kind", "good", 1)

    def full(*args: object, **kwargs: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cache.os, "replace", full)
    assert cache.store("kind", "key", 2) is False
    assert sorted(p.name for p in (tmp_path / "kind").iterdir()) == ["good.pickle"]
    monkeypatch.undo()
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path))
    assert cache.store("kind", "unpicklable", lambda: None) is False
    assert sorted(p.name for p in (tmp_path / "kind").iterdir()) == ["good.pickle"]


def test_an_entry_is_written_beside_its_place_then_renamed(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path))
    renames: list[tuple[str, str]] = []
    original = cache.os.replace

    def watched(source: str, target: str) -> None:
        renames.append((str(source), str(target)))
        original(source, target)

    monkeypatch.setattr(cache.os, "replace", watched)
    assert cache.store("kind", "key", 1)
    (source, target), = renames
    assert Path(source).parent == tmp_path / "kind"  # same folder: an atomic rename
    assert Path(source).name.startswith(".incoming-") and target.endswith("key.pickle")


def test_clear_and_prune_survive_entries_removed_meanwhile(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Another process may remove an entry between the listing and the unlink.
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path))
    for key in ("a", "b", "c"):
        assert cache.store("kind", key, b"x" * 1000)
    listed = cache._entries(tmp_path)
    (tmp_path / "kind" / "a.pickle").unlink()
    monkeypatch.setattr(cache, "_entries", lambda folder: listed)
    assert cache.prune(tmp_path, limit=0) == 3
    for key in ("a", "b", "c"):
        assert cache.store("kind", key, b"x" * 1000)
    listed = cache._entries(tmp_path)
    stray = tmp_path / "kind" / ".incoming-left"
    stray.write_bytes(b"half")
    (tmp_path / "kind" / "b.pickle").unlink()
    assert cache.clear() == (3, sum(size for _, size, _ in listed))
    assert list((tmp_path / "kind").iterdir()) == []


def test_prune_keeps_a_cache_exactly_at_its_bound(tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path))
    assert cache.store("kind", "a", b"x" * 1000) and cache.store("kind", "b", b"x" * 1000)
    total = sum(size for _, size, _ in cache._entries(tmp_path))
    assert cache.prune(tmp_path, limit=total) == 0
    assert cache.prune(tmp_path, limit=total - 1) == 1


def test_an_unreadable_entry_is_skipped_by_the_listing(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path))
    for key in ("a", "b", "c"):
        assert cache.store("kind", key, b"x" * 100)
    real_stat = Path.stat

    def flaky(self: Path, *args: object, **kwargs: object):  # noqa: ANN202
        if self.name == "a.pickle":
            raise FileNotFoundError(self)
        return real_stat(self, *args, **kwargs)

    monkeypatch.setattr(Path, "stat", flaky)
    assert sorted(p.stem for _, _, p in cache._entries(tmp_path)) == ["b", "c"]


def test_the_platform_tag_names_the_interpreter() -> None:
    import sys

    major, minor = sys.version_info[:2]
    assert cache.platform_tag() == f"{sys.platform}-py{major}{minor}"
