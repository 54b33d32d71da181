"""Many instantiate/free cycles of every built FMU, then interpreter exit, in child processes.

pythonfmu 0.7.0 releases Python references it does not own (the slave module's namespace
on every fmi2Instantiate; a failed instance's objects after an exception), which the
FMUs' base class compensates (``fmus/common/arm2_fmi.py``, ``_PINS``). An over-release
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
(``python -m pytest tests/test_teardown_stress.py -m slow``) and of the default one:

* ``_pin_module_namespace`` returning at once: every child crashed (rc -11, 12 of 12
  with 3 cycles, 12 of 12 with 15), both allocators, before the end of its loop;
* ``_pin_before_fatal`` returning at once: every child crashed (rc -11, 12 of 12);
  a single failed BodyTilt initialization, then exit, passes silently 30 times in 30
  with the default allocator and crashes AT EXIT 30 times in 30 under the debug
  allocator: the damage of the once-in-88-sessions abort at interpreter exit;
* the workarounds in place: 0 crashes in 20 children of 15 cycles (10 with each
  allocator; 2400 instances, 600 failed initializations, 600 refused states).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.fmu_harness import BUILT

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[1]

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
from tests.fmu_harness import open_slaves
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
