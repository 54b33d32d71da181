"""A second system plugs into ``orchestrate`` the way arm2 does, without touching
``orchestrator/``: a package with a real ``.dist-info`` (found through ``PYTHONPATH``)
registers a product (a one-ramp SSP built from the test FMU ``CoRamp``) and
subcommands through the ``orchestrator.products`` / ``orchestrator.commands`` entry
points. The commands run as the console script does, in a subprocess."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import zipfile
from importlib.metadata import EntryPoint
from pathlib import Path

import pytest

from orchestrator import plugins
from orchestrator.errors import PluginError
from tests.support.ssp_helpers import component, write_ssd

REPO = Path(__file__).resolve().parents[2]
ORCHESTRATE = Path(sys.executable).with_name("orchestrate")
TEST_FMUS = REPO / "tests" / "support" / "fmus"

pytestmark = pytest.mark.integration

_BUILD = """
from pathlib import Path

from fmus.build import FmuSource, build_fmu, write_zip
from orchestrator.artifacts import Product

HERE = Path(__file__).resolve().parent
TEST_FMUS = Path({test_fmus!r})


def _fmus(dest):
    return [build_fmu(FmuSource("CoRamp", TEST_FMUS, ()), dest)]


PRODUCT = Product(name="demo", archive=HERE.parent / "demo.ssp", sources=HERE.parent / "demo",
                  build_fmus=_fmus, inputs=lambda: {{"fmu/CoRamp.py": TEST_FMUS / "CoRamp.py"}},
                  write_zip=write_zip)
"""
_COMMANDS = """
from orchestrator.errors import UsageError
from orchestrator.plugins import Command


def _arguments(parser):
    parser.add_argument("--name", default="world")


def _hello(args):
    if args.name == "nobody":
        raise UsageError("hello: --name nobody: there is nobody to greet")
    print(f"hello {args.name}")
    return 0


HELLO = Command(help="greet from the demo system", add_arguments=_arguments, run=_hello)


def _bad_arguments(parser):
    parser.add_argument("--fine")
    raise RuntimeError("cannot declare\\nits arguments")


def _crash(args):
    return 1 / 0


BADARGS = Command(help="declares its arguments badly", add_arguments=_bad_arguments,
                  run=_hello)
CRASH = Command(help="crashes", add_arguments=lambda parser: None, run=_crash)
NOEXIT = Command(help="returns no exit code", add_arguments=lambda parser: None,
                 run=lambda args: "done")
QUIET = Command(help="returns None", add_arguments=lambda parser: None,
                run=lambda args: None)
"""
_BAD_HELP = """
from orchestrator.plugins import Command

COMMAND = Command(help=5, add_arguments=lambda parser: None, run=lambda args: 0)
"""
_ENTRY_POINTS = """
[orchestrator.products]
demo = demo_robot.build:PRODUCT

[orchestrator.commands]
hello = demo_robot.commands:HELLO
broken = demo_robot.missing:COMMAND
run = demo_robot.commands:HELLO
badargs = demo_robot.commands:BADARGS
crash = demo_robot.commands:CRASH
noexit = demo_robot.commands:NOEXIT
quiet = demo_robot.commands:QUIET
badhelp = demo_robot.badhelp:COMMAND
"""


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An installed plugin distribution ``demo-robot`` and its SSP sources."""
    root = tmp_path_factory.mktemp("site")
    package = root / "demo_robot"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "build.py").write_text(_BUILD.format(test_fmus=str(TEST_FMUS)))
    (package / "commands.py").write_text(_COMMANDS)
    (package / "badhelp.py").write_text(_BAD_HELP)
    info = root / "demo_robot-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: demo-robot\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(textwrap.dedent(_ENTRY_POINTS))
    sources = root / "demo"
    sources.mkdir()
    write_ssd(sources, [component("ramp", "CoRamp")], [], stop_time=0.5, step_size=0.1)
    return root


def _orchestrate(site: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(REPO)])}
    return subprocess.run([str(ORCHESTRATE), *args], cwd=site, env=env, capture_output=True,
                          text=True, timeout=300)


def _last_time(csv: Path) -> float:
    return float(csv.read_text().splitlines()[-1].split(",")[0])


def test_plugin_commands_are_listed_next_to_the_built_in_ones(site: Path) -> None:
    done = _orchestrate(site, "--help")
    assert done.returncode == 0, done.stderr
    for command in ("run", "validate", "build", "compare", "report", "hello", "broken"):
        assert command in done.stdout
    assert "greet from the demo system" in done.stdout
    assert "(cannot be loaded:" in done.stdout
    assert done.stderr.strip() == ("orchestrate: warning: entry point 'run' of group "
                                   "orchestrator.commands is ignored: a built-in command "
                                   "has that name")


def test_a_plugin_command_runs_and_its_errors_are_one_line(site: Path) -> None:
    done = _orchestrate(site, "hello", "--name", "robot")
    assert (done.returncode, done.stdout) == (0, "hello robot\n"), done.stderr
    refused = _orchestrate(site, "hello", "--name", "nobody")
    assert refused.returncode == 2
    assert refused.stderr.splitlines()[-1] == ("orchestrate: error: hello: --name nobody: "
                                               "there is nobody to greet")
    usage = _orchestrate(site, "hello", "--nonsense")
    assert usage.returncode == 2 and "unrecognized arguments: --nonsense" in usage.stderr


def test_a_plugin_that_does_not_load_fails_alone(site: Path) -> None:
    done = _orchestrate(site, "broken", "anything", "--at-all")
    assert done.returncode == 2
    last = done.stderr.splitlines()[-1]
    assert last.startswith("orchestrate: error: entry point 'broken' of group "
                           "orchestrator.commands (demo_robot.missing:COMMAND) cannot be "
                           "loaded: ModuleNotFoundError: No module named 'demo_robot.missing'")
    assert "Traceback" not in done.stderr


def test_the_product_is_built_on_demand_rebuilt_when_stale_and_by_build(site: Path) -> None:
    archive = site / "demo.ssp"
    archive.unlink(missing_ok=True)
    first = _orchestrate(site, "demo.ssp", "-o", "r.csv")
    assert first.returncode == 0, first.stderr
    assert first.stdout.startswith("built demo.ssp from its sources\n")
    assert _last_time(site / "r.csv") == 0.5
    with zipfile.ZipFile(archive) as packed:
        assert sorted(packed.namelist()) == ["SystemStructure.ssd", "resources/CoRamp.fmu",
                                             "resources/build-manifest.json"]
    again = _orchestrate(site, "demo.ssp", "-o", "r.csv")
    assert again.returncode == 0 and "built" not in again.stdout  # current: left alone
    ssd = site / "demo" / "SystemStructure.ssd"
    ssd.write_text(ssd.read_text().replace('stopTime="0.5"', 'stopTime="0.3"'))
    stale = _orchestrate(site, "demo.ssp", "-q", "-o", "r.csv")
    assert stale.returncode == 0, stale.stderr
    assert _last_time(site / "r.csv") == 0.3  # the edited stop time: rebuilt
    built = _orchestrate(site, "build", "demo", "--dest", "out")
    assert built.returncode == 0, built.stderr
    assert built.stdout.splitlines() == ["built out/CoRamp.fmu (validate_fmu: no problems)",
                                         f"built {archive}"]
    unknown = _orchestrate(site, "build", "nosuch")
    assert unknown.returncode == 2
    assert unknown.stderr.splitlines()[-1] == ("orchestrate: error: build: unknown product "
                                               "'nosuch' (registered: arm2, demo)")


def test_an_entry_point_of_the_wrong_kind_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    points = [EntryPoint(name="pi", value="math:pi", group="g"),
              EntryPoint(name="pi", value="math:tau", group="g")]  # a duplicate: first wins
    monkeypatch.setattr(plugins, "entry_points", lambda group: points)
    assert plugins.entry_point_names("g") == ["pi"]
    assert plugins.load("g", "pi", float) == pytest.approx(3.141592653589793)
    with pytest.raises(PluginError, match=r"^entry point 'pi' of group g \(math:pi\) is a "
                                          r"float, not a Command$"):
        plugins.load("g", "pi", plugins.Command)
    with pytest.raises(PluginError, match=r"^no entry point 'e' in group g \(installed: pi\)$"):
        plugins.load("g", "e", float)


def test_a_product_that_does_not_load_stops_runs_with_one_line(tmp_path: Path) -> None:
    """Which archive the broken product would have built is unknown: a run does not go
    on with a possibly stale archive."""
    info = tmp_path / "broken_robot-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-robot\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[orchestrator.products]\n"
                                           "broken = broken_robot.build:PRODUCT\n")
    write_ssd(tmp_path, [], [])
    done = _orchestrate(tmp_path, "validate", "SystemStructure.ssd")
    assert done.returncode == 2
    assert done.stderr.strip() == (
        "orchestrate: error: entry point 'broken' of group orchestrator.products "
        "(broken_robot.build:PRODUCT) cannot be loaded: ModuleNotFoundError: No module "
        "named 'broken_robot'")


def test_a_plugin_whose_arguments_fail_breaks_no_other_command(site: Path) -> None:
    """Every built-in command and ``--help`` still work beside it; using it is one line."""
    listing = _orchestrate(site, "--help")
    assert listing.returncode == 0 and "hello" in listing.stdout, listing.stderr
    assert "badargs" in listing.stdout and "badhelp" in listing.stdout
    for args in (["hello"], ["validate", "--help"], ["compare", "--help"],
                 ["sweep", "--help"], ["run", "--help"], ["hello", "--help"]):
        done = _orchestrate(site, *args)
        assert done.returncode == 0 and "Traceback" not in done.stderr, (args, done.stderr)
    for words in (["--help"], ["--fine", "x"]):
        used = _orchestrate(site, "badargs", *words)
        assert used.returncode == 2 and "add_arguments failed" in used.stderr, used.stderr
    used = _orchestrate(site, "badargs", "--fine", "x")
    assert used.returncode == 2 and "Traceback" not in used.stderr
    assert used.stderr.splitlines()[-1] == (
        "orchestrate: error: command 'badargs' of group orchestrator.commands: its "
        "add_arguments failed: RuntimeError: cannot declare its arguments")
    help_text = _orchestrate(site, "badhelp")
    assert help_text.returncode == 2 and help_text.stderr.splitlines()[-1].startswith(
        "orchestrate: error: entry point 'badhelp' of group orchestrator.commands "
        "(demo_robot.badhelp:COMMAND) cannot be loaded: TypeError: Command.help is a int, "
        "not a str")


def test_a_plugin_that_crashes_or_returns_no_exit_code_is_one_line(site: Path) -> None:
    # (the first stderr line of every command here: the warning about the plugin 'run')
    crash = _orchestrate(site, "crash")
    assert (crash.returncode, crash.stderr.splitlines()[1:]) == (
        2, ["orchestrate: error: command 'crash' failed: ZeroDivisionError: division by "
            "zero"])
    noexit = _orchestrate(site, "noexit")
    assert (noexit.returncode, noexit.stderr.splitlines()[1:]) == (
        2, ["orchestrate: error: command 'noexit' returned 'done', not an exit code "
            "(0-255)"])
    quiet = _orchestrate(site, "quiet")
    assert (quiet.returncode, quiet.stderr.splitlines()[1:]) == (0, [])


@pytest.mark.parametrize("damage", [b"[orchestrator.commands]\nx\n",  # no '='
                                    b"[orchestrator.commands]\n\xff = a:b\n"])  # no UTF-8
def test_a_distribution_whose_entry_points_cannot_be_read_is_skipped(
        site: Path, tmp_path: Path, damage: bytes) -> None:
    damaged = tmp_path / "damaged-0.1.dist-info"
    damaged.mkdir()
    (damaged / "METADATA").write_text("Metadata-Version: 2.1\nName: damaged\nVersion: 0.1\n")
    (damaged / "entry_points.txt").write_bytes(damage)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(site), str(REPO)])}
    done = subprocess.run([str(ORCHESTRATE), "hello"], cwd=site, env=env,
                          capture_output=True, text=True, timeout=300)
    assert (done.returncode, done.stdout) == (0, "hello world\n"), done.stderr
    warning = done.stderr.splitlines()
    assert any(line.startswith(f"orchestrate: warning: the entry points of {damaged} cannot "
                               "be read and are ignored: ") for line in warning), warning
    assert "Traceback" not in done.stderr
