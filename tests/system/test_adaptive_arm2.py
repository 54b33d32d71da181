"""``--tolerance`` on arm2 sees the body's roll: the compared signals include the
body's unconnected state outputs, and the tilt follows the tolerance.

Run with the paper's loads (``body.load_model=0``, ``rotation.P=1.105``): with the
whole arm's loads the drives' jerk outputs, the mean slope of their current over the
last 1-ms control period, feed the loads' rates, and below the control period the
step-doubling estimate of a jerk does not shrink with the step (it jumps at every
sample), so error control stops at its minimum step (docs/orchestrator.md).

The body's connected outputs (gravity loads and their derivatives) depend only on the
joint pose, which the drives follow exactly whatever the step; when only those were
compared, the step-doubling estimate stayed far below 1 at the 1.5-s step limit and
every tolerance from 1e-3 to 1e-6 ended 3-4e-2 deg of tilt off the reference
(``benchmarks/bench_adaptive.py --stop-time 15``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv
from scipy.interpolate import CubicSpline

from orchestrator import adaptive
from orchestrator.observers import Recorder
from orchestrator.run import run_ssp
from orchestrator.settings import RunSettings

pytestmark = pytest.mark.integration

REFERENCE_CSV = Path(__file__).resolve().parents[2] / "ssp" / "reference" / "arm2_ref.csv"


def test_tilt_error_follows_the_tolerance(arm2_ssp: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    compared: list[tuple[str, str]] = []
    bind = adaptive.ErrorControlled._bind

    def recording_bind(self: adaptive.ErrorControlled, master: object) -> object:
        signals = bind(self, master)
        compared.extend(self._names)
        return signals

    monkeypatch.setattr(adaptive.ErrorControlled, "_bind", recording_bind)
    recorder = Recorder()
    paper_loads = (("body.load_model", "0"), ("rotation.P", "1.105"))
    run_ssp(arm2_ssp, RunSettings(stop_time=15.0, tolerance=1e-4, overrides=paper_loads,
                                   variables=("body.tilt",)), [recorder])
    for output in ("tilt", "phi", "phi_dot"):
        assert ("body", output) in compared
    result = recorder.array()
    reference = read_csv(str(REFERENCE_CSV))
    tilt = CubicSpline(reference["time"], reference["body.tilt"])
    error = float(np.max(np.abs(result["body.tilt"] - tilt(result["time"]))))
    # measured 1.48e-4 deg in 97 steps (the along-line reading; against the whole-arm
    # reference, which the paper's loads leave within that); with the body's state left
    # out of the estimate the roll went unseen (3.63e-2 deg of the former roll-only tilt)
    assert error < 1.4e-3
