"""Test FMU for interrupts, hangs, crashes and stray threads: y(t) = t.

Configured through the environment, read when the instance is created, so that even
instantiation can be observed and delayed:

``COHAZARD_DIR``
    Folder in which the FMU touches one marker file per stage it reaches:
    ``instantiate``, ``enter_init``, ``exit_init``, ``step`` (the first step that
    ends after ``COHAZARD_AT``) and ``terminate``.
``COHAZARD_SLEEP_<STAGE>``
    Seconds to sleep in that stage (upper-case stage name) after touching its
    marker; a large value is a hang.
``COHAZARD_AT``
    Time [s] from which the ``step`` stage applies (default 0).
``COHAZARD_CRASH``
    ``segv`` (read address 0) or ``exit`` (``os._exit(7)``) in the ``step`` stage.
``COHAZARD_THREAD``
    ``1``: the instance starts a non-daemon thread that never ends.
"""

import ctypes
import os
import threading
import time
from pathlib import Path

from conforming_slave import ConformingSlave


class CoHazard(ConformingSlave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.t = 0.0
        self.declare("y", "output", unit="s", depends_on=(), getter=lambda: self.t)
        env = os.environ
        self.hazard_dir = env.get("COHAZARD_DIR", "")
        self.hazard_at = float(env.get("COHAZARD_AT", "0"))
        self.hazard_crash = env.get("COHAZARD_CRASH", "")
        self.hazard_stepped = False
        if env.get("COHAZARD_THREAD") == "1":
            threading.Thread(target=self._forever, daemon=False).start()
        self._stage("instantiate")

    @staticmethod
    def _forever():
        while True:
            time.sleep(0.05)

    def _stage(self, stage):
        if self.hazard_dir:
            Path(self.hazard_dir, stage).touch()
        seconds = float(os.environ.get(f"COHAZARD_SLEEP_{stage.upper()}", "0"))
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            time.sleep(0.01)

    def setup_experiment(self, start_time, stop_time, tolerance):
        self.t = start_time

    def enter_initialization_mode(self):
        self._stage("enter_init")

    def exit_initialization_mode(self):
        super().exit_initialization_mode()
        self._stage("exit_init")

    def do_step(self, current_time, step_size):
        end = current_time + step_size
        if not self.hazard_stepped and end >= self.hazard_at - 1e-12:
            self.hazard_stepped = True
            if self.hazard_crash == "segv":
                ctypes.string_at(0)
            elif self.hazard_crash == "exit":
                os._exit(7)
            self._stage("step")
        self.t = end
        return True

    def terminate(self):
        self._stage("terminate")
