"""Entry points (orchestrator.plugins) in-process, on a stand-in for
:func:`importlib.metadata.entry_points`: groups kept apart, one scan per group,
names sorted, and the exact messages of a missing or broken entry point."""

from __future__ import annotations

from importlib.metadata import EntryPoint

import pytest

from orchestrator import plugins
from orchestrator.errors import PluginError


@pytest.fixture()
def registry(monkeypatch: pytest.MonkeyPatch) -> dict[str, list[str]]:
    """Two groups of entry points; ``asked`` lists the groups looked up."""
    groups = {"g1": [EntryPoint(name="tau", value="math:tau", group="g1"),
                     EntryPoint(name="e", value="math:e", group="g1")],
              "g2": [EntryPoint(name="bad", value="no_such_module_x:Y", group="g2")],
              "empty": []}
    asked: list[str] = []

    def entry_points(group: str) -> list[EntryPoint]:
        asked.append(group)
        return groups[group]

    monkeypatch.setattr(plugins, "entry_points", entry_points)
    return {"asked": asked}


def test_groups_are_kept_apart_sorted_and_scanned_once(registry: dict[str, list[str]]
                                                       ) -> None:
    assert plugins.entry_point_names("g1") == ["e", "tau"]
    assert plugins.entry_point_names("g2") == ["bad"]
    assert plugins.entry_point_names("g1") == ["e", "tau"]
    assert registry["asked"] == ["g1", "g2"]
    assert plugins.load_group("g1", float) == {"e": pytest.approx(2.718281828459045),
                                               "tau": pytest.approx(6.283185307179586)}
    assert registry["asked"] == ["g1", "g2"]


def test_a_missing_entry_point_names_the_installed_ones(registry: dict[str, list[str]]
                                                        ) -> None:
    with pytest.raises(PluginError) as missing:
        plugins.load("g1", "pi", float)
    assert str(missing.value) == "no entry point 'pi' in group g1 (installed: e, tau)"
    with pytest.raises(PluginError) as none:
        plugins.load("empty", "pi", float)
    assert str(none.value) == "no entry point 'pi' in group empty (installed: none)"


def test_an_entry_point_that_does_not_import_is_one_plugin_error(
        registry: dict[str, list[str]]) -> None:
    with pytest.raises(PluginError) as broken:
        plugins.load_group("g2", float)
    assert str(broken.value) == (
        "entry point 'bad' of group g2 (no_such_module_x:Y) cannot be loaded: "
        "ModuleNotFoundError: No module named 'no_such_module_x'")
    assert broken.value.__cause__ is None and broken.value.__suppress_context__


def test_an_entry_point_of_another_kind_is_refused_by_load_group(
        registry: dict[str, list[str]]) -> None:
    with pytest.raises(PluginError) as wrong:
        plugins.load_group("g1", plugins.Command)
    assert str(wrong.value) == ("entry point 'e' of group g1 (math:e) is a float, not a "
                                "Command")
