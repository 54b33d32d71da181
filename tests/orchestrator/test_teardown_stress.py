"""Many instantiate/free cycles of every built FMU, then interpreter exit, in child processes.

pythonfmu 0.7.0 releases Python references it does not own (the slave module's namespace
on every fmi2Instantiate; a failed instance's objects after an exception), which the
FMUs' base class compensates (``fmus/common/conforming_slave.py``, ``_PINS``). An over-release
frees an object that is still in use; the heap damage shows up later, typically when
the interpreter tears everything down at exit (glibc: ``corrupted double-linked list``,
return code -6). A test session that builds a few FMUs saw that about once in 88 runs,
so a single short session is no test: each child process here runs every FMU through
fmpy many times, in every life-cycle path that pythonfmu handles differently:

* instantiate, initialize, step, get/set/serialize/deserialize/free FMU states, free;
* a state blob the FMU refuses (fmi2Fatal from a Python exception), then free;
* an initialization that fails on an invalid parameter (fmi2Fatal), then free;
* one instance of each FMU left instantiated at exit (torn down by the interpreter).

Each child runs twice: with the default allocator and under ``PYTHONMALLOC=debug``.
Python's debug allocator fills freed memory and checks every free, so an object
released once too often crashes the process at once instead of damaging the heap
silently: that is what makes a rare abort at exit reproducible.

Measured (2-core machine) in a scratch copy of the tree with one workaround
neutralized (the FMUs rebuilt from it), each child of the slow test
(``python -m pytest tests/orchestrator/test_teardown_stress.py -m slow``) and of the default one:

* ``_pin_module_namespace`` returning at once: every child crashed (rc -11, 12 of 12
  with 3 cycles, 12 of 12 with 15), both allocators, before the end of its loop;
* ``_pin_before_fatal`` returning at once: every child crashed (rc -11, 12 of 12);
  a single failed BodyTilt initialization, then exit, passes silently 30 times in 30
  with the default allocator and crashes AT EXIT 30 times in 30 under the debug
  allocator: the damage of the once-in-88-sessions abort at interpreter exit;
* the workarounds in place: 0 crashes in 20 children of 15 cycles (10 with each
  allocator; 2400 instances, 600 failed initializations, 600 refused states).

A third defect of pythonfmu 0.7.0 is in its C++ library, not in a reference count: the
first PythonFMU library a process loads stays loaded until exit, and there it releases
its state object twice (``orchestrator/teardown.py``), which aborts about every second
``orchestrate`` process under a warm bytecode cache. The tests at the end run whole
console processes (``tests/support/exit_stress.py``) and check that ``orchestrate`` releases
that state before it exits.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.teardown import mapped_libraries
from tests.support.exit_stress import VALGRIND, run_once, stress
from tests.support.fmu_harness import BUILT

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[2]

#: One start value per FMU that its initialization refuses (fmi2Fatal from pythonfmu).
INVALID = {
    "JointMotorRevolute": {"P": 0.0},
    "JointMotorPrismatic": {"P": 0.0},
    "QuinticPlanner": {"order": 4},
    "BodyTilt": {"m_arm": 0.0},
}

#: What the child prints on stderr when the heap or an object was damaged.
DAMAGE = ("corrupted", "double free", "free(): invalid", "malloc(): ", "Fatal Python error",
          "Segmentation fault")

_CHILD = r"""
import gc, json, sys
sys.path.insert(0, sys.argv[1])
from pathlib import Path
from tests.support.fmu_harness import open_slaves
fmu_dir, cycles, invalid = Path(sys.argv[2]), int(sys.argv[3]), json.loads(sys.argv[4])
counts = {"instances": 0, "states": 0, "refused_states": 0, "failed_inits": 0}
for _ in range(cycles):
    for name, values in invalid.items():
        with open_slaves(fmu_dir / f"{name}.fmu", count=2) as (slave, failing):
            slave.start()
            first = slave.run(0, 3)
            state = slave.fmu.getFMUstate()
            blob = bytes(slave.fmu.serializeFMUstate(state))
            later = slave.run(3, 2)
            slave.fmu.setFMUstate(state)
            assert slave.run(3, 2) == later
            copy = slave.fmu.deSerializeFMUstate(blob)
            slave.fmu.setFMUstate(copy)
            slave.fmu.freeFMUstate(copy)
            slave.fmu.freeFMUstate(state)
            counts["states"] += 2
            try:
                slave.fmu.deSerializeFMUstate(b"not a state")
            except Exception:
                counts["refused_states"] += 1
            try:
                failing.start(values=values)
            except Exception:
                counts["failed_inits"] += 1
            counts["instances"] += 2
        gc.collect()
# One instance of each FMU is still instantiated when the interpreter exits.
left = []
for name in invalid:
    context = open_slaves(fmu_dir / f"{name}.fmu")
    (slave,) = context.__enter__()
    slave.start()
    slave.run(0, 2)
    left.append((context, slave))
counts["left_at_exit"] = len(left)
print(json.dumps(counts), flush=True)
"""


def run_children(fmu_dir: Path, processes: int, cycles: int, repo: Path = REPO,
                 debug_allocator: bool = False) -> list[subprocess.CompletedProcess]:
    """``processes`` child processes, one after the other, each ``cycles`` cycles."""
    env = dict(os.environ)
    if debug_allocator:
        env["PYTHONMALLOC"] = "debug"
    return [subprocess.run([sys.executable, "-c", _CHILD, str(repo), str(fmu_dir),
                            str(cycles), json.dumps(INVALID)],
                           capture_output=True, text=True, timeout=600, env=env, cwd=repo)
            for _ in range(processes)]


def _assert_clean(results: list[subprocess.CompletedProcess], cycles: int) -> None:
    expected = {"instances": 2 * cycles * len(INVALID), "states": 2 * cycles * len(INVALID),
                "refused_states": cycles * len(INVALID), "failed_inits": cycles * len(INVALID),
                "left_at_exit": len(INVALID)}
    for number, result in enumerate(results):
        damage = [word for word in DAMAGE if word in result.stderr]
        assert (result.returncode, damage) == (0, []), (
            f"child {number}: rc {result.returncode}: {result.stderr[-2000:]}")
        assert json.loads(result.stdout.strip().splitlines()[-1]) == expected


def test_every_built_fmu_has_an_invalid_value() -> None:
    assert set(INVALID) == set(BUILT)


def test_instantiate_free_cycles_then_exit(fmu_dir: Path) -> None:
    """Default run: one child of 3 cycles with each allocator (~4 s); this catches each
    workaround's removal (measured: every child crashed)."""
    _assert_clean(run_children(fmu_dir, processes=1, cycles=3), cycles=3)
    _assert_clean(run_children(fmu_dir, processes=1, cycles=3, debug_allocator=True), cycles=3)


@pytest.mark.slow
def test_instantiate_free_cycles_then_exit_many_processes(fmu_dir: Path) -> None:
    """6 children of 15 cycles, 3 with each allocator (~55 s)."""
    _assert_clean(run_children(fmu_dir, processes=3, cycles=15), cycles=15)
    _assert_clean(run_children(fmu_dir, processes=3, cycles=15, debug_allocator=True),
                  cycles=15)


# -- the console's exit: PythonFMU's library state (orchestrator/teardown.py) --------

_RELEASE_CHILD = r"""
import sys
sys.path.insert(0, sys.argv[1])
from pathlib import Path
from orchestrator.teardown import release_pythonfmu_states
from tests.support.fmu_harness import open_slaves
counts = [release_pythonfmu_states()]
with open_slaves(Path(sys.argv[2])) as (slave,):
    slave.start()
    slave.run(0, 2)
counts += [release_pythonfmu_states(), release_pythonfmu_states()]
print(counts, flush=True)
"""


def test_mapped_libraries_keep_the_path_of_a_removed_file(tmp_path: Path) -> None:
    maps = tmp_path / "maps"
    maps.write_text(
        "7f30-7f31 r--p 00000000 00:2a 113 /tmp/x/binaries/linux64/Model.so (deleted)\n"
        "7f31-7f32 r-xp 00013000 00:2a 113 /tmp/x/binaries/linux64/Model.so (deleted)\n"
        "7f40-7f41 r--p 00000000 08:01 7 /usr/lib/x86_64-linux-gnu/libc.so.6\n"
        "7f50-7f51 rw-p 00000000 00:00 0 \n"
        "7ffd-7ffe rw-p 00000000 00:00 0 [stack]\n"
        "5600-5601 r--p 00000000 08:01 9 /usr/bin/python3.11\n")
    assert mapped_libraries(str(maps)) == ["/tmp/x/binaries/linux64/Model.so",
                                           "/usr/lib/x86_64-linux-gnu/libc.so.6"]


def test_the_pythonfmu_state_is_released_only_where_a_library_is_loaded(fmu_dir: Path) -> None:
    """None before an FMU is loaded; after it is freed its library is still mapped (the
    first PythonFMU library of a process stays, the one that aborts at exit) and its
    state is released; a second release finds it empty and is harmless."""
    done = subprocess.run([sys.executable, "-c", _RELEASE_CHILD, str(REPO),
                           str(fmu_dir / "QuinticPlanner.fmu")],
                          capture_output=True, text=True, timeout=300, cwd=REPO)
    assert (done.returncode, done.stdout.strip()) == (0, "[0, 1, 1]"), done.stderr[-2000:]


#: The console process, with a last Python exit handler (registered first, so it runs
#: after orchestrate's) that prints the 16 bytes of ``pyState`` (the shared pointer that
#: the library frees twice at exit when it is still set) of each loaded PythonFMU library.
_STATE_AT_EXIT = r"""
import atexit, ctypes, os, sys
from orchestrator.teardown import mapped_libraries

def report():
    offset = int(os.environ["PYSTATE_OFFSET"], 16)
    bases = {}
    with open("/proc/self/maps") as maps:
        for line in maps:
            fields = line.split(None, 5)
            if len(fields) == 6 and int(fields[2], 16) == 0:
                bases.setdefault(fields[5].rstrip("\n").removesuffix(" (deleted)"),
                                 int(fields[0].split("-")[0], 16))
    for path in mapped_libraries():
        try:
            library = ctypes.CDLL(path, mode=os.RTLD_NOLOAD)
        except OSError:
            continue
        if hasattr(library, "finalizePythonInterpreter") and hasattr(library, "fmi2Instantiate"):
            words = ctypes.string_at(bases[path] + offset, 16).hex()
            print("pyState", os.path.basename(path), words, flush=True)

atexit.register(report)
sys.argv[0] = "orchestrate"
from orchestrator.cli import main
if os.environ.get("STATE_AT_EXIT_VIA") == "argv":  # as a program calling main(argv) would
    sys.exit(main(sys.argv[1:]))
sys.exit(main())
"""


def _pystate_offset() -> str:
    """Address of ``pyState`` in PythonFMU's export library (each FMU's binary is a copy)."""
    import pythonfmu

    library = (Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64"
               / "libpythonfmu-export.so")
    symbols = subprocess.run(["nm", str(library)], capture_output=True, text=True,
                             check=True).stdout
    (address,) = [line.split()[0] for line in symbols.splitlines()
                  if line.endswith(" _ZN12_GLOBAL__N_17pyStateE")]
    return address


@pytest.mark.skipif(not sys.platform.startswith("linux") or shutil.which("nm") is None,
                    reason="needs Linux and nm")
@pytest.mark.parametrize("via", ["console", "argv"])
def test_console_leaves_no_pythonfmu_state_to_the_exit_handlers(arm2_ssp: Path,
                                                                tmp_path: Path, via: str) -> None:
    """Deterministic (~2 s): once the exit handler that loading an FMU registers has
    run, the library that stays loaded holds no state, so neither of its two exit-time
    destructors frees anything; for the console and for a program that calls
    ``main(argv)`` (the handler comes with the first FmuSlave, not with the console).
    Without the release the pointer is set (measured: 1 library, words non-zero) and
    freed twice at exit."""
    done = subprocess.run(
        [sys.executable, "-c", _STATE_AT_EXIT, str(arm2_ssp), "-q", "-o",
         str(tmp_path / "out.csv"), "--stop-time", "0.05"],
        cwd=REPO, capture_output=True, text=True, timeout=300,
        env={**os.environ, "PYSTATE_OFFSET": _pystate_offset(), "STATE_AT_EXIT_VIA": via})
    assert done.returncode == 0, done.stderr[-2000:]
    states = [line.split() for line in done.stdout.splitlines() if line.startswith("pyState")]
    assert len(states) == 1, done.stdout  # the first PythonFMU library loaded stays
    assert states[0][2] == "00" * 16, states


def test_console_runs_do_not_abort_at_exit_under_a_warm_bytecode_cache() -> None:
    """The reproducer of the abort: ``orchestrate ssp/arm2.ssp -q --stop-time 0.5`` (the
    product archive: rebuilt first if stale, like any run of it) through the console
    entry point, with a bytecode cache kept across runs; 1 + 10 runs, ~1.2 s each.
    Measured without the release (orchestrator/cli.py at eb77d44): rc -6 ``corrupted
    double-linked list`` in 13 of 30, 9 of 20 and 7 of 10 warm runs, 0 of 30 cold, and
    this test failed with 7 of its 11 runs aborted (0 with the release). The same runs
    on an archive elsewhere (the ``arm2_ssp`` fixture), with pytest's variables in the
    child's environment or with the cache under pytest's longer temporary path aborted
    0 times: the abort needs one heap layout, which is why the test above checks the
    cause itself."""
    tally = stress(["pycache-warm"], 11)  # the first run fills the cache
    assert (dict(tally.codes["pycache-warm"]), tally.failures) == ({0: 11}, []), [
        (o.code, o.damage, o.leftovers, o.stderr[-500:]) for o in tally.failures]


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="needs valgrind")
def test_console_exit_touches_no_freed_memory_of_a_pythonfmu_library(
        arm2_ssp: Path, tmp_path: Path) -> None:
    """Deterministic: memcheck reports the double release (an invalid access in
    ``finalizePythonInterpreter`` to a block freed by an exit handler) at every exit
    that does not release the state first. The same run with the release switched off
    (``orchestrator.teardown.install`` replaced) is the control that shows the check
    can fail; the console must be clean. ~70 s (2 runs of 0.05 s under memcheck)."""
    console = run_once("malloc", archive=arm2_ssp, stop_time=0.05, wrap=VALGRIND,
                       timeout=1200)
    assert console.code == 0 and "finalizePythonInterpreter" not in console.stderr, (
        console.stderr[-3000:])
    api = subprocess.run(
        [*VALGRIND, sys.executable, "-c",
         "import sys; import orchestrator.teardown as t; t.install = lambda: None; "
         "from orchestrator.cli import main; sys.exit(main(sys.argv[1:]))",
         str(arm2_ssp), "-q", "-o", str(tmp_path / "api.csv"), "--stop-time", "0.05"],
        cwd=REPO, capture_output=True, text=True, timeout=1200,
        env={**os.environ, "PYTHONMALLOC": "malloc"})
    assert api.returncode == 0, api.stderr[-3000:]
    assert "finalizePythonInterpreter" in api.stderr, api.stderr[-3000:]
