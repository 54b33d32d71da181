"""Third-party hosts on the current arm2 archive and its exported single FMU, through
``benchmarks/hosts.py`` (the figures of the host table in docs/third-party-tools.md).

Each host runs in a subprocess with the Python of its own environment; the reference
is ``orchestrate`` on the same archive in this process, never data a host made.
Bounds are 10x the measured deviation [deg] (the figure in the comment); a host that
needs no deviation bound asserts its failure.

Default run: the hosts this environment already has (libcosim through libcosimpy of
the ``test`` extra, fmpy.ssp), about 20 s. The hosts that need a virtual environment
of their own (Ecos, fmipp, fmu-manipulation-toolbox, cofmupy, the OMSimulator probe)
are marked ``slow`` and run with ``python -m pytest tests/system/test_hosts.py -m slow``
(``python -m pytest -m slow`` runs them with the rest of the slow tests); each
environment is made once into ``$ARM2_HOSTS_DIR`` (default ``build/hosts/``) and
reused. A host whose environment cannot be made here (no network, a missing system
package) is skipped with the reason. The single FMU in fmpy, libcosim and Ecos is
tested in tests/orchestrator/export/test_export.py.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

from benchmarks import hosts

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def targets(arm2_ssp: Path, tmp_path_factory: pytest.TempPathFactory) -> hosts.Targets:
    """The session's archive and ``orchestrate``'s run of it (no export)."""
    return hosts.prepare(tmp_path_factory.mktemp("hosts"), ssp=arm2_ssp, export=False)


@pytest.fixture(scope="module")
def exported(targets: hosts.Targets, tmp_path_factory: pytest.TempPathFactory
             ) -> hosts.Targets:
    """The same, with the archive exported as one FMU."""
    fmu = hosts.export_single_fmu(targets.ssp, tmp_path_factory.mktemp("hosts_fmu") / "arm2.fmu")
    return dataclasses.replace(targets, fmu=fmu)


def run(name: str, targets: hosts.Targets, tmp_path: Path) -> dict[str, Any]:
    line = hosts.run_host(hosts.HOSTS[name], targets, tmp_path)
    if line["status"] == "unavailable":
        pytest.skip(line["error"])
    return line


def check_deviation(line: dict[str, Any], largest: tuple[float, float],
                    at_stop: tuple[float, float]) -> None:
    """``line`` ran all 1501 points; its deviations (tilt, tilt_cross) are within the
    bounds, and zero where the bound is zero."""
    assert line["status"] == "ok", line.get("error")
    assert line["rows"] == line["shared"] == 1501
    for found, bounds in ((line["max"], largest), (line["at_stop"], at_stop)):
        for name, bound in zip(hosts.CHECKED, bounds):
            assert found[name] <= bound, (name, found[name])
            if bound == 0:
                assert found[name] == 0.0


# -- the default run: hosts this environment has ------------------------------------------

def test_libcosim_runs_the_archive_as_it_is(targets: hosts.Targets, tmp_path: Path) -> None:
    """No step, no set name: the annotation's 10 ms and every binding. Its algorithm
    has no settle pass, so it differs from ``orchestrate`` during the motion."""
    pytest.importorskip("libcosimpy")
    line = run("libcosim-ssp", targets, tmp_path)
    # measured 7.10e-9 and 2.68e-6 over the run, 1.3e-13 and 2.74e-8 at 15 s
    check_deviation(line, (7.1e-8, 2.7e-5), (1.3e-12, 2.7e-7))
    assert line["max"]["body.tilt_cross"] > 0  # not the same coupling


def test_fmpy_ssp_as_it_is_ignores_the_bindings_and_starts_from_zero(
        targets: hosts.Targets, tmp_path: Path) -> None:
    line = run("fmpy-ssp", targets, tmp_path)
    assert line["status"] == "ok"
    # the drives start at q = 0, not at the plan's first pose: measured 2.99 deg across
    # the line (at 0.76 s), 0.0192 deg along it (0.27 s)
    assert line["max"]["body.tilt_cross"] > 1.0
    assert line["max"]["body.tilt"] > 1e-3
    # its float time takes one step more: 1501 rows, the last one ending at 15.01 s
    assert line["rows"] == 1501 and line["shared"] == 1500


def test_fmpy_ssp_with_the_benchmarks_workaround(targets: hosts.Targets,
                                                 tmp_path: Path) -> None:
    """The SSD's bindings as ``parameter_set`` and one initial exchange: it follows the
    plan, with a start-up transient (the drives initialized before the body)."""
    line = run("fmpy-ssp-workaround", targets, tmp_path)
    assert line["status"] == "ok" and line["shared"] == 1500
    # measured 4.24e-5 (at 0.15 s) and 7.72e-5 (0.47 s); 1.3e-13 and 2.20e-7 at 15 s
    for name, bound in zip(hosts.CHECKED, (4.2e-4, 7.7e-4)):
        assert 0 < line["max"][name] <= bound
    for name, bound in zip(hosts.CHECKED, (1.3e-12, 2.2e-6)):
        assert line["at_stop"][name] <= bound


def test_an_unknown_host_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stopped:
        hosts.main(["--hosts", "libcosim-ssp,ecos"])
    assert stopped.value.code == 2
    assert "unknown host 'ecos'" in capsys.readouterr().err


# -- hosts in virtual environments of their own (slow) -----------------------------------

@pytest.mark.slow
def test_ecos_runs_the_archive_given_the_step_and_the_set_name(
        targets: hosts.Targets, tmp_path: Path) -> None:
    line = run("ecos-ssp", targets, tmp_path)
    # measured as libcosim: 7.10e-9 and 2.68e-6 over the run, 1.3e-13, 2.74e-8 at 15 s
    check_deviation(line, (7.1e-8, 2.7e-5), (1.3e-12, 2.7e-7))


@pytest.mark.slow
@pytest.mark.parametrize("name, largest, at_stop", [
    # measured 4.99e-7 (the CSV's 6 decimals) and 3.10e-6; 4.58e-7, 2.86e-7 at 15 s
    ("ecos-cli-ssp", (5.0e-6, 3.1e-5), (4.6e-6, 2.9e-6)),
    # measured 4.99e-7 and 4.99e-7 (the rounding only); 4.58e-7, 2.86e-7 at 15 s
    ("ecos-cli-fmu", (5.0e-6, 5.0e-6), (4.6e-6, 2.9e-6)),
])
def test_the_ecos_program_needs_libpython_preloaded(
        exported: hosts.Targets, tmp_path: Path, name: str,
        largest: tuple[float, float], at_stop: tuple[float, float]) -> None:
    line = run(name, exported, tmp_path)
    check_deviation(line, largest, at_stop)
    notes = line["notes"]
    # without the preload it dies of SIGSEGV before it writes anything
    assert notes["without LD_PRELOAD"] == "exit -11, 0 bytes of output, 0 CSV"
    assert notes["LD_PRELOAD"].endswith(".so")
    assert notes["digits"] == "9.983102"  # 6 decimals


@pytest.mark.slow
def test_fmipp_with_a_master_of_its_own(exported: hosts.Targets, tmp_path: Path) -> None:
    line = run("fmipp-ssp", exported, tmp_path)
    # measured 7.10e-9 and 2.79e-6 over the run, 1.3e-13 and 2.96e-8 at 15 s
    check_deviation(line, (7.1e-8, 2.8e-5), (1.3e-12, 3.0e-7))
    check_deviation(run("fmipp-fmu", exported, tmp_path), (0, 0), (0, 0))


@pytest.mark.slow
def test_fmu_manipulation_toolbox(exported: hosts.Targets, tmp_path: Path) -> None:
    from_ssp = run("fmt-ssp", exported, tmp_path)
    assert from_ssp["status"] == "failed"
    assert from_ssp["error"].startswith("the container built from the .ssp has 0 outputs "
                                        "and 0 parameters")
    from_json = run("fmt-json", exported, tmp_path)
    assert "Start value missmatch for string" in from_json["notes"]["with the String bindings"]
    assert from_json["notes"]["String bindings dropped"] == 5
    # the start-up transient of fmpy.ssp's workaround: measured 4.24e-5 and 7.72e-5,
    # 1.3e-13 and 2.20e-7 at 15 s
    check_deviation(from_json, (4.2e-4, 7.7e-4), (1.3e-12, 2.2e-6))
    assert from_json["max"]["body.tilt"] > 1e-6
    check_deviation(run("fmt-fmu", exported, tmp_path), (0, 0), (0, 0))


@pytest.mark.slow
def test_cofmupy_sets_every_variable_as_a_real(exported: hosts.Targets,
                                               tmp_path: Path) -> None:
    from_ssp = run("cofmupy-ssp", exported, tmp_path)
    # planner.order (Integer) through fmi2SetReal: the FMU refuses, pythonfmu's fatal
    assert from_ssp["status"] == "failed"
    assert from_ssp["error"] == "start: FMICallException: fmi2SetReal failed with status 4 " \
                                "(fatal)."
    # with the Real bindings only it reads the Boolean outputs with fmi2GetReal
    fatal_read = "step 1 (t = 0 s): FMICallException: fmi2GetReal failed with status 4 (fatal)."
    assert from_ssp["notes"]["with the Real bindings only"] == fatal_read
    from_fmu = run("cofmupy-fmu", exported, tmp_path)
    assert from_fmu["status"] == "failed" and from_fmu["error"] == fatal_read


@pytest.mark.slow
def test_omsimulator_has_no_wheel(tmp_path: Path) -> None:
    """Probed with pip (the package index only): the result is "unavailable"."""
    env = hosts.ENVIRONMENTS["omsimulator"]
    with pytest.raises(hosts.HostUnavailable, match="No matching distribution"):
        hosts.env_python(env, tmp_path)
