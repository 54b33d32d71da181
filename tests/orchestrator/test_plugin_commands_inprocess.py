"""Plugin commands in-process (``orchestrator.cli`` and ``orchestrator.plugins`` on a
stand-in for the installed entry points): a broken command fails alone, in one line,
whatever part of it is broken; a damaged distribution is skipped with a warning."""

from __future__ import annotations

import argparse
from importlib.metadata import EntryPoint
from typing import Any

import pytest

from orchestrator import cli, plugins
from orchestrator.errors import PluginError
from orchestrator.plugins import Command

HERE = __name__


def _hello_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--name", default="world")
    parser.set_defaults(greeting="hello")


def _hello(args: argparse.Namespace) -> int:
    print(f"{args.greeting} {args.name}")
    return 3 if args.name == "three" else 0


def _bad_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--half")
    raise ValueError("cannot\n  declare")


HELLO = Command(help="greets", add_arguments=_hello_arguments, run=_hello,
                description="Greets at length.")
BADARGS = Command(help="bad arguments", add_arguments=_bad_arguments, run=_hello)
CRASH = Command(help="crashes", add_arguments=lambda p: None,
                run=lambda a: {}["missing"])
NONE = Command(help="returns None", add_arguments=lambda p: None, run=lambda a: None)
TEXT = Command(help="returns text", add_arguments=lambda p: None, run=lambda a: "0")
FLAG = Command(help="returns True", add_arguments=lambda p: None, run=lambda a: True)
BIG = Command(help="returns 256", add_arguments=lambda p: None, run=lambda a: 256)
NEGATIVE = Command(help="returns -1", add_arguments=lambda p: None, run=lambda a: -1)
TOP = Command(help="returns 255", add_arguments=lambda p: None, run=lambda a: 255)
USAGE = Command(help="raises a UsageError", add_arguments=lambda p: None,
                run=lambda a: (_ for _ in ()).throw(cli.UsageError("usage: told so")))
INTERRUPT = Command(help="interrupted", add_arguments=lambda p: None,
                    run=lambda a: (_ for _ in ()).throw(KeyboardInterrupt()))
NOT_A_COMMAND = 42


@pytest.fixture()
def installed(monkeypatch: pytest.MonkeyPatch) -> None:
    names = ["hello", "badargs", "crash", "none", "text", "flag", "big", "negative",
             "top", "usage", "interrupt", "wrongkind"]
    objects = {"wrongkind": "NOT_A_COMMAND"}
    points = [EntryPoint(name=n, value=f"{HERE}:{objects.get(n, n.upper())}",
                         group=plugins.COMMANDS_GROUP) for n in names]
    monkeypatch.setattr(plugins, "entry_points",
                        lambda group: points if group == plugins.COMMANDS_GROUP else [])


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = cli.main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_a_good_command_runs_with_its_arguments_and_defaults(
        installed: None, capsys: pytest.CaptureFixture[str]) -> None:
    assert run(capsys, "hello", "--name", "robot") == (0, "hello robot\n", "")
    assert run(capsys, "hello", "--name", "three")[0] == 3
    code, out, _ = run(capsys, "none")
    assert (code, out) == (0, "")
    assert run(capsys, "top")[0] == 255
    with pytest.raises(SystemExit):
        cli.main(["hello", "--help"])
    assert "Greets at length." in capsys.readouterr().out


@pytest.mark.parametrize(("argv", "message"), [
    (["badargs"], "command 'badargs' of group orchestrator.commands: its add_arguments "
                  "failed: ValueError: cannot declare"),
    (["badargs", "--half", "x", "--help"], "its add_arguments failed"),
    (["crash"], "command 'crash' failed: KeyError: 'missing'"),
    (["text"], "command 'text' returned '0', not an exit code (0-255)"),
    (["flag"], "command 'flag' returned True, not an exit code (0-255)"),
    (["big"], "command 'big' returned 256, not an exit code (0-255)"),
    (["negative"], "command 'negative' returned -1, not an exit code (0-255)"),
    (["usage"], "usage: told so"),
    (["wrongkind"], "is a int, not a Command"),
])
def test_a_broken_command_is_one_line_exit_2(installed: None, argv: list[str], message: str,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("orchestrate: error: ")
    assert message in err


def test_an_interrupt_in_a_command_is_not_its_defect(installed: None,
                                                     capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    assert run(capsys, "interrupt") == (130, "", "orchestrate: interrupted\n")


def test_the_listing_and_the_built_in_commands_survive_broken_ones(
        installed: None, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        cli.main(["--help"])
    assert done.value.code == 0
    listing = capsys.readouterr().out
    assert "greets" in listing and "(cannot be loaded: command 'badargs'" in listing
    with pytest.raises(SystemExit) as done:
        cli.main(["validate", "--help"])
    assert done.value.code == 0


def test_command_fields_are_checked_when_it_is_built() -> None:
    for kwargs, message in (
            ({"help": 5}, "Command.help is a int, not a str"),
            ({"help": None}, "Command.help is a NoneType, not a str"),
            ({"description": b"x"}, "Command.description is a bytes, not a str"),
            ({"add_arguments": "x"}, "Command.add_arguments is not callable"),
            ({"run": 3}, "Command.run is not callable")):
        fields: dict[str, Any] = {"help": "h", "add_arguments": print, "run": print,
                                  **kwargs}
        with pytest.raises(TypeError, match=f"^{message}$"):
            Command(**fields)
    assert Command(help="h", add_arguments=print, run=print, description=None).help == "h"


class _Dist:
    def __init__(self, name: str, points: list[EntryPoint] | None, path: str = "") -> None:
        self.metadata = {"Name": name}
        self._points = points
        self._path = path or f"/site/{name}.dist-info"

    @property
    def entry_points(self) -> list[EntryPoint]:
        if self._points is None:
            raise TypeError("Pair.__new__() missing 1 required positional argument")
        return self._points


def test_a_damaged_distribution_is_skipped_with_a_warning(
        capsys: pytest.CaptureFixture[str]) -> None:
    good = EntryPoint(name="a", value="m:A", group="g")
    other = EntryPoint(name="b", value="m:B", group="h")
    shadowed = EntryPoint(name="c", value="m:C", group="g")
    dists = [_Dist("Good_Pkg", [good, other]), _Dist("broken", None),
             _Dist("good-pkg", [shadowed]), _Dist("late", [shadowed])]
    assert list(plugins._readable_points(dists, "g")) == [good, shadowed]
    err = capsys.readouterr().err
    assert err == ("orchestrate: warning: the entry points of /site/broken.dist-info cannot "
                   "be read and are ignored: TypeError: Pair.__new__() missing 1 required "
                   "positional argument\n")


def test_a_damaged_installation_falls_back_to_one_distribution_at_a_time(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    def damaged(group: str) -> list[EntryPoint]:
        raise UnicodeDecodeError("utf-8", b"\xff", 0, 1, "invalid start byte")

    point = EntryPoint(name="z", value="m:Z", group="g9")
    monkeypatch.setattr(plugins, "entry_points", damaged)
    monkeypatch.setattr(plugins, "distributions",
                        lambda: [_Dist("x", None, "/x"), _Dist("y", [point])])
    assert plugins.entry_point_names("g9") == ["z"]
    assert "the entry points of /x cannot be read" in capsys.readouterr().err


def test_a_plugin_with_a_built_in_name_is_ignored_and_the_rest_load(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """'validate' comes before 'wrongkind' in the names: the ones after it still load."""
    points = [EntryPoint(name="validate", value=f"{HERE}:HELLO", group=plugins.COMMANDS_GROUP),
              EntryPoint(name="wrongkind", value=f"{HERE}:NOT_A_COMMAND",
                         group=plugins.COMMANDS_GROUP)]
    monkeypatch.setattr(plugins, "entry_points",
                        lambda group: points if group == plugins.COMMANDS_GROUP else [])
    code, _, err = run(capsys, "wrongkind")
    assert code == 2 and "is a int, not a Command" in err
    assert err.splitlines()[0] == ("orchestrate: warning: entry point 'validate' of group "
                                   "orchestrator.commands is ignored: a built-in command has "
                                   "that name")


# == Entry points on a stand-in for importlib.metadata.entry_points ===============================
# Found by mutation testing.
# Entry points (orchestrator.plugins) in-process, on a stand-in for
# :func:`importlib.metadata.entry_points`: groups kept apart, one scan per group,
# names sorted, and the exact messages of a missing or broken entry point.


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
