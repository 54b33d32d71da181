"""Per-call costs of the arm2 FMUs through fmpy, next to an empty pythonfmu slave.

For JointMotor (servo mode with its default parameters, and voltage mode at U = 24 V),
QuinticPlanner, BodyTilt and EmptySlave (benchmarks/fmus/EmptySlave.py, the floor) it
measures, at h = 1 ms:

(a) one doStep through fmpy's ``FMU2Slave.doStep``;
(b) the same through fmpy's ctypes wrapper ``fmu.fmi2DoStep(fmu.component, t, h, 1)``
    and through the bare ctypes function pointer fmpy loaded (without fmpy's `_call`
    wrapper; the loop tests the status itself);
(c) fmi2GetReal of all outputs: ``FMU2Slave.getReal(list)`` against preallocated
    ctypes arrays passed to ``fmu.fmi2GetReal`` (and to the bare pointer); also one
    output, and fmi2SetReal of all inputs;
(d) instantiation: ``FMU2Slave(...)`` + ``instantiate()`` + ``setupExperiment`` +
    ``enter``/``exitInitializationMode``, for the first instance in a fresh process
    and for later instances of the same FMU in that process.

(a)-(c): mean over ``--steps`` calls (default 5000) on a fresh instance, best of
``--repeats`` (default 7), all FMUs and call levels interleaved round-robin.
(d): median over ``--processes`` fresh processes (default 5) of the first instance,
and over the ``--instances``-1 later instances in each (default 5 per process).

Run from the repository root::

    python -m benchmarks.bench_fmus [--json out.json]

``--host-time`` runs instead the host-time benchmark: the cost of one JointMotor per
step and its matrix-exponential count when the host's time is (a) orchestrate's integer
ticks, (b) summed in floating point, (c) on 0.7-ms steps, (d) on random steps of
0.2-2 ms summed in floating point; arm2 as a whole under ``orchestrate`` and under
``fmpy.ssp.simulate_ssp`` (float time); BodyTilt per step (setReal, doStep, getReal).
Every variant runs in a fresh process (two versions of a model module cannot share
one), all interleaved round-robin, medians of ``--repeats``. ``--baseline REV`` adds
the same for the sources of git revision ``REV`` (``git archive``), for before/after
ratios in one run::

    python -m benchmarks.bench_fmus --host-time --baseline HEAD --repeats 3
"""

from __future__ import annotations

import argparse
import ctypes
import io
import json
import math
import os
import random
import subprocess
import sys
import tarfile
import tempfile
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if __package__ in (None, ""):  # run as a script
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import (
    REPO,
    best,
    build_bench_fmus,
    fmt,
    machine_facts,
    median,
    ratio,
    table,
    write_json,
)

H = 1e-3
LEVELS = ("fmpy", "wrapper", "pointer", "pydll")
FMPY_LEVELS = LEVELS[:3]  # as fmpy loads the library (tables a-c); "pydll": table (e)
LEVEL_TITLES = {
    "fmpy": "FMU2Slave API",
    "wrapper": "fmu.fmi2*(…) + preallocated arrays",
    "pointer": "bare ctypes pointer + preallocated arrays",
    "pydll": "the same pointer loaded with ctypes.PyDLL (the interpreter lock kept)",
}


@dataclass
class Case:
    label: str
    fmu: str
    start: dict[str, Any] = field(default_factory=dict)


CASES = [
    Case("JointMotor (servo)", "JointMotor"),
    Case("JointMotor (voltage, U = 24 V)", "JointMotor", {"mode": 0, "U": 24.0}),
    Case("QuinticPlanner", "QuinticPlanner"),
    Case("BodyTilt", "BodyTilt"),
    Case("EmptySlave", "EmptySlave"),
]
FLOOR = "EmptySlave"


# -- instances ------------------------------------------------------------------------

class Model:
    """An extracted FMU and what the benchmarks need of its model description."""

    def __init__(self, fmu_path: Path, unzip_root: Path) -> None:
        import fmpy

        self.md = fmpy.read_model_description(str(fmu_path))
        self.unzip = str(unzip_root / fmu_path.stem)
        fmpy.extract(str(fmu_path), self.unzip)
        self.identifier = self.md.coSimulation.modelIdentifier
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.outputs = [v.valueReference for v in self.md.modelVariables
                        if v.causality == "output" and v.type == "Real"]
        self.inputs = [(v.valueReference, float(v.start or 0.0)) for v in self.md.modelVariables
                       if v.causality == "input" and v.type == "Real"]


def set_start_values(fmu: Any, model: Model, values: dict[str, Any]) -> None:
    for name, value in values.items():
        var = model.variables[name]
        if var.type == "Real":
            fmu.setReal([var.valueReference], [float(value)])
        elif var.type in ("Integer", "Enumeration"):
            fmu.setInteger([var.valueReference], [int(value)])
        elif var.type == "Boolean":
            fmu.setBoolean([var.valueReference], [bool(value)])
        else:
            fmu.setString([var.valueReference], [str(value)])


_counter = 0


def open_instance(model: Model, start: dict[str, Any]) -> Any:
    """A fresh, initialized instance (time 0)."""
    from fmpy.fmi2 import FMU2Slave

    global _counter
    _counter += 1
    fmu = FMU2Slave(guid=model.md.guid, unzipDirectory=model.unzip,
                    modelIdentifier=model.identifier, instanceName=f"bench{_counter}")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    set_start_values(fmu, model, start)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu


def close_instance(fmu: Any) -> None:
    fmu.terminate()
    fmu.freeInstance()


# -- (a)-(c): call costs -----------------------------------------------------------------

@dataclass
class CallArgs:
    """The arguments of the timed calls, built once per instance before any timer runs.

    ``out_list``/``in_list`` and ``in_start`` are the Python lists the FMU2Slave API
    takes; the ``*_vrs``/``*_vals`` ctypes arrays are what the wrapper and pointer
    levels pass (values in the FMU's units, value references as in the model
    description).
    """

    out_list: list[int]
    n_out: int
    out_vrs: Any
    out_vals: Any
    one_vrs: Any
    one_vals: Any
    in_list: list[int]
    in_start: list[float]
    n_in: int
    in_vrs: Any
    in_vals: Any


def call_args(model: Model, start: dict[str, Any]) -> CallArgs:
    """The lists and preallocated ctypes arrays for every Real output and input of
    ``model``, the inputs at their values in ``start`` (else their start values)."""
    from fmpy.fmi2 import fmi2Real, fmi2ValueReference

    out_list = list(model.outputs)
    n_out = len(out_list)
    in_list = [vr for vr, _ in model.inputs]
    in_start = [start.get(_name_of(model, vr), value) for vr, value in model.inputs]
    n_in = len(in_list)
    return CallArgs(out_list=out_list, n_out=n_out,
                    out_vrs=(fmi2ValueReference * n_out)(*out_list),
                    out_vals=(fmi2Real * n_out)(),
                    one_vrs=(fmi2ValueReference * 1)(out_list[0]),
                    one_vals=(fmi2Real * 1)(),
                    in_list=in_list, in_start=in_start, n_in=n_in,
                    in_vrs=(fmi2ValueReference * n_in)(*in_list),
                    in_vals=(fmi2Real * n_in)(*in_start))


def time_fmpy_calls(fmu: Any, args: CallArgs, times: list[float], warmup: int,
                    steps: int) -> dict[str, float]:
    """Seconds of ``steps`` calls each through fmpy's FMU2Slave API: doStep (after
    ``warmup`` untimed steps, on the instants ``times`` [s]), getReal of all outputs
    and of the first, setReal of all inputs (when there are any)."""
    do_step, get_real, set_real = fmu.doStep, fmu.getReal, fmu.setReal
    out_list, in_list, in_start, n_in = args.out_list, args.in_list, args.in_start, args.n_in
    result: dict[str, float] = {}
    for t in times[:warmup]:
        do_step(t, H)
    t0 = time.perf_counter()
    for t in times[warmup:]:
        do_step(t, H)
    result["doStep"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(steps):
        get_real(out_list)
    result["get_all"] = time.perf_counter() - t0
    first = out_list[:1]
    t0 = time.perf_counter()
    for _ in range(steps):
        get_real(first)
    result["get_one"] = time.perf_counter() - t0
    if n_in:
        t0 = time.perf_counter()
        for _ in range(steps):
            set_real(in_list, in_start)
        result["set_all"] = time.perf_counter() - t0
    return result


def ctypes_functions(fmu: Any, level: str) -> tuple[Any, Any, Any]:
    """(fmi2DoStep, fmi2GetReal, fmi2SetReal) at ``level``: fmpy's ``fmu.fmi2*``
    wrappers ("wrapper"), the ctypes function pointers fmpy loaded, without its status
    check ("pointer"), or the same functions of the same library loaded with
    ``ctypes.PyDLL`` ("pydll"): ctypes then keeps the interpreter lock during the call
    instead of releasing it for pythonfmu to take it again."""
    if level == "wrapper":
        return fmu.fmi2DoStep, fmu.fmi2GetReal, fmu.fmi2SetReal
    names = ("fmi2DoStep", "fmi2GetReal", "fmi2SetReal")
    functions = fmu._functions
    if level == "pointer":
        return tuple(functions[name] for name in names)  # type: ignore[return-value]
    library = ctypes.PyDLL(fmu.dll._name)  # the loaded library: dlopen counts it again
    kept = []
    for name in names:
        function = getattr(library, name)
        function.argtypes, function.restype = functions[name].argtypes, \
            functions[name].restype
        kept.append(function)
    return tuple(kept)  # type: ignore[return-value]


def time_ctypes_calls(fmu: Any, level: str, args: CallArgs, times: list[float],
                      warmup: int, steps: int) -> dict[str, float]:
    """Seconds of ``steps`` calls each at the ctypes ``level`` (see
    :func:`ctypes_functions`) on the preallocated arrays: the calls of
    :func:`time_fmpy_calls`, every status tested in the loop."""
    do_step, get_real, set_real = ctypes_functions(fmu, level)
    comp = fmu.component
    out_vrs, out_vals, n_out = args.out_vrs, args.out_vals, args.n_out
    one_vrs, one_vals = args.one_vrs, args.one_vals
    in_vrs, in_vals, n_in = args.in_vrs, args.in_vals, args.n_in
    result: dict[str, float] = {}
    for t in times[:warmup]:
        if do_step(comp, t, H, 1):
            raise RuntimeError("fmi2DoStep failed")
    t0 = time.perf_counter()
    for t in times[warmup:]:
        if do_step(comp, t, H, 1):
            raise RuntimeError("fmi2DoStep failed")
    result["doStep"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(steps):
        if get_real(comp, out_vrs, n_out, out_vals):
            raise RuntimeError("fmi2GetReal failed")
    result["get_all"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(steps):
        if get_real(comp, one_vrs, 1, one_vals):
            raise RuntimeError("fmi2GetReal failed")
    result["get_one"] = time.perf_counter() - t0
    if n_in:
        t0 = time.perf_counter()
        for _ in range(steps):
            if set_real(comp, in_vrs, n_in, in_vals):
                raise RuntimeError("fmi2SetReal failed")
        result["set_all"] = time.perf_counter() - t0
    return result


def measure_calls(model: Model, start: dict[str, Any], level: str, steps: int,
                  warmup: int = 50) -> dict[str, float | None]:
    """µs per call of doStep, getReal (all outputs, one output) and setReal (all inputs)
    at one call level, on a fresh instance."""
    fmu = open_instance(model, start)
    try:
        times = [i * H for i in range(warmup + steps)]
        args = call_args(model, start)
        if level == "fmpy":
            result = time_fmpy_calls(fmu, args, times, warmup, steps)
        else:
            result = time_ctypes_calls(fmu, level, args, times, warmup, steps)
        return {k: (None if v is None else 1e6 * v / steps) for k, v in result.items()}
    finally:
        close_instance(fmu)


def _name_of(model: Model, vr: int) -> str:
    for name, var in model.variables.items():
        if var.valueReference == vr and var.type == "Real":
            return name
    return ""


def ctypes_floor(steps: int) -> dict[str, float]:
    """µs per iteration of an empty Python loop and of a ctypes call into libc."""
    libc = ctypes.CDLL(None)
    labs = libc.labs
    labs.argtypes = [ctypes.c_long]
    labs.restype = ctypes.c_long
    floors = {}
    for name, body in (("loop", None), ("ctypes", labs)):
        samples = []
        for _ in range(5):
            t0 = time.perf_counter()
            if body is None:
                for _i in range(steps):
                    pass
            else:
                for i in range(steps):
                    body(i)
            samples.append(1e6 * (time.perf_counter() - t0) / steps)
        floors[name] = best(samples)
    return floors


# -- (d): instantiation, in fresh processes ------------------------------------------------

def _child(spec: dict[str, Any]) -> None:
    """Runs in a fresh process: time ``spec['instances']`` instantiations (ms)."""
    from fmpy.fmi2 import FMU2Slave

    kept, samples = [], []
    for n in range(spec["instances"]):
        t0 = time.perf_counter()
        fmu = FMU2Slave(guid=spec["guid"], unzipDirectory=spec["unzip"],
                        modelIdentifier=spec["identifier"], instanceName=f"inst{n}")
        t1 = time.perf_counter()
        fmu.instantiate()
        t2 = time.perf_counter()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        t3 = time.perf_counter()
        kept.append(fmu)
        samples.append({"construct": 1e3 * (t1 - t0), "instantiate": 1e3 * (t2 - t1),
                        "initialize": 1e3 * (t3 - t2), "total": 1e3 * (t3 - t0)})
    for fmu in kept:
        close_instance(fmu)
    sys.stdout.write(json.dumps(samples))


def measure_instantiation(model: Model, processes: int, instances: int
                          ) -> dict[str, dict[str, float]]:
    spec = {"guid": model.md.guid, "unzip": model.unzip, "identifier": model.identifier,
            "instances": instances}
    runs = []
    for _ in range(processes):
        out = subprocess.run([sys.executable, "-m", "benchmarks.bench_fmus", "--_child",
                              json.dumps(spec)], capture_output=True, text=True, check=True,
                             cwd=str(Path(__file__).resolve().parent.parent))
        runs.append(json.loads(out.stdout))
    keys = ("construct", "instantiate", "initialize", "total")
    first = {k: median([run[0][k] for run in runs]) for k in keys}
    later = {k: median([s[k] for run in runs for s in run[1:]]) for k in keys} \
        if instances > 1 else {}
    return {"first": first, "later": later}


# -- report -----------------------------------------------------------------------------

def report(calls: dict[str, dict[str, dict[str, float | None]]],
           inst: dict[str, dict[str, dict[str, float]]], floors: dict[str, float],
           n_outputs: dict[str, int], n_inputs: dict[str, int]) -> str:
    base = calls[FLOOR]
    parts = []

    rows = []
    for case in CASES:
        c = calls[case.label]
        row = [case.label]
        for level in FMPY_LEVELS:
            row += [fmt(c[level]["doStep"]), ratio(c[level]["doStep"], base[level]["doStep"])]
        row.append(ratio(c["fmpy"]["doStep"], c["pointer"]["doStep"]))
        rows.append(row)
    parts.append("### (a, b) one doStep, h = 1 ms [µs per call]\n\n" + table(
        ["FMU", "FMU2Slave.doStep", "× Empty", "fmu.fmi2DoStep", "× Empty",
         "ctypes pointer", "× Empty", "FMU2Slave / pointer"], rows))

    rows = []
    for case in CASES:
        c = calls[case.label]
        row = [case.label, str(n_outputs[case.fmu])]
        for level in FMPY_LEVELS:
            row += [fmt(c[level]["get_all"]), ratio(c[level]["get_all"],
                                                    base[level]["get_all"])]
        row.append(ratio(c["fmpy"]["get_all"], c["wrapper"]["get_all"]))
        rows.append(row)
    parts.append("### (c) fmi2GetReal of all Real outputs [µs per call]\n\n" + table(
        ["FMU", "outputs", "FMU2Slave.getReal", "× Empty", "fmu.fmi2GetReal prealloc.",
         "× Empty", "ctypes pointer prealloc.", "× Empty", "FMU2Slave / prealloc."], rows))

    rows = []
    for case in CASES:
        c = calls[case.label]
        row = [case.label]
        for level in ("fmpy", "wrapper"):
            row += [fmt(c[level]["get_one"]), ratio(c[level]["get_one"],
                                                    base[level]["get_one"])]
        row.append(str(n_inputs[case.fmu]))
        for level in ("fmpy", "wrapper"):
            row.append(fmt(c[level].get("set_all")))
        rows.append(row)
    parts.append("### (c') getReal of one output, setReal of all Real inputs [µs per call]\n\n"
                 + table(["FMU", "getReal(1) FMU2Slave", "× Empty", "getReal(1) prealloc.",
                          "× Empty", "inputs", "setReal(all) FMU2Slave",
                          "setReal(all) prealloc."], rows))

    rows = []
    bf, bl = inst[FLOOR]["first"], inst[FLOOR].get("later", {})
    for name in dict.fromkeys(case.fmu for case in CASES):  # one row per FMU
        f, later = inst[name]["first"], inst[name].get("later", {})
        rows.append([name, fmt(f["total"], 1), ratio(f["total"], bf["total"]),
                     f"{f['construct']:.1f} / {f['instantiate']:.1f} / {f['initialize']:.1f}",
                     fmt(later.get("total"), 1), ratio(later.get("total"), bl.get("total")),
                     f"{later['construct']:.1f} / {later['instantiate']:.1f} / "
                     f"{later['initialize']:.1f}" if later else "—"])
    parts.append("### (d) instantiation [ms, median]: FMU2Slave() + instantiate() + "
                 "setupExperiment + enter/exitInitializationMode\n\n" + table(
                     ["FMU", "first in process", "× Empty",
                      "construct / instantiate / init", "later instances", "× Empty",
                      "construct / instantiate / init"], rows))
    rows = []
    for case in CASES:
        c = calls[case.label]
        row = [case.label]
        for metric in ("doStep", "get_all", "set_all"):
            kept, released = c["pydll"].get(metric), c["pointer"].get(metric)
            row += [fmt(released), fmt(kept),
                    "—" if kept is None or released is None else f"{released - kept:+.2f}"]
        rows.append(row)
    parts.append("### (e) the interpreter lock: released by ctypes (CDLL, as fmpy loads the "
                 "library) or kept (PyDLL) [µs per call]\n\n" + table(
                     ["FMU", "doStep CDLL", "doStep PyDLL", "saved", "getReal(all) CDLL",
                      "PyDLL", "saved", "setReal(all) CDLL", "PyDLL", "saved"], rows))
    parts.append(f"Floors on this machine: an empty Python `for` iteration "
                 f"{floors['loop'] * 1e3:.0f} ns; a ctypes call into libc `labs` "
                 f"{floors['ctypes']:.2f} µs.")
    return "\n\n".join(parts)


# -- host-time: FMU cost under different representations of the host's time ------------

HOST_PATTERNS = {
    "tick": "orchestrate's 1-ns ticks, 1 ms",
    "float": "time summed in floating point, 1 ms",
    "0.7ms": "ticks, 0.7-ms steps (not whole periods)",
    "varying": "float-summed random steps of 0.2-2 ms",
}
_BUILD_SSP = """
import sys
from pathlib import Path
sys.path.insert(0, sys.argv[1])
try:
    from arm2.build import build_ssp
except ImportError:
    from orchestrator.artifacts import build_ssp
build_ssp(Path(sys.argv[2]))
"""
_BUILD_FMUS = """
import sys
from pathlib import Path
sys.path.insert(0, sys.argv[1])
from fmus.build import build_fmu
for name in sys.argv[3:]:
    build_fmu(name, Path(sys.argv[2]))
"""


def host_instants(pattern: str, stop: float) -> tuple[list[float], list[float]]:
    """Communication points and step sizes [s] a host of ``pattern`` hands an FMU."""
    if pattern in ("tick", "0.7ms"):
        ticks = 10**6 if pattern == "tick" else 7 * 10**5
        n = round(stop * 1e9) // ticks
        return [(k * ticks) / 1e9 for k in range(n)], [ticks / 1e9] * n
    rng = random.Random(1)
    instants, steps, t = [], [], 0.0
    while t < stop - 1e-9:
        h = 1e-3 if pattern == "float" else rng.uniform(0.2e-3, 2e-3)
        instants.append(t)
        steps.append(h)
        t += h
    return instants, steps


def build_tree(tree: Path, dest: Path) -> dict[str, Path]:
    """JointMotorRevolute, BodyTilt and arm2.ssp built from the sources in ``tree``
    (each in a fresh process, with ``tree`` first on the path)."""
    dest.mkdir(parents=True, exist_ok=True)
    subprocess.run([sys.executable, "-c", _BUILD_FMUS, str(tree), str(dest),
                    "JointMotorRevolute", "BodyTilt"], check=True, cwd=str(tree))
    subprocess.run([sys.executable, "-c", _BUILD_SSP, str(tree), str(dest / "arm2.ssp")],
                   check=True, cwd=str(tree), capture_output=True)
    return {"JointMotor": dest / "JointMotorRevolute.fmu", "BodyTilt": dest / "BodyTilt.fmu",
            "arm2": dest / "arm2.ssp"}


def _count_model_calls(fmu_or_ssp: Path, folder: Path) -> dict[str, int]:
    """Import the joint motor's Python modules from ``fmu_or_ssp`` (its
    JointMotorRevolute FMU's resources, unpacked into ``folder``) as the FMUs will find
    them (one process imports each once), and count the exponentials and closed-form
    holds of the drives' steppers (``joint_motor_plant.expm``, ``hold_matrices``; the
    energy forms' quadrature nodes use their own binding and are not counted)."""
    with zipfile.ZipFile(fmu_or_ssp) as archive:
        if fmu_or_ssp.suffix == ".ssp":
            inner = next(n for n in archive.namelist() if n.endswith("JointMotorRevolute.fmu"))
            data = archive.read(inner)
        else:
            data = fmu_or_ssp.read_bytes()
    folder.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(io.BytesIO(data)) as fmu:
        for name in fmu.namelist():
            if name.startswith("resources/") and name.endswith(".py"):
                (folder / Path(name).name).write_bytes(fmu.read(name))
    sys.path.insert(0, str(folder))
    import importlib

    model = importlib.import_module("joint_motor_model")
    # Before the model was split (a --baseline revision) the steppers lived in it.
    plant = (importlib.import_module("joint_motor_plant")
             if (folder / "joint_motor_plant.py").exists() else model)
    counts = {"exponentials": 0, "closed_forms": 0}
    for name, key in (("expm", "exponentials"), ("hold_matrices", "closed_forms")):
        real = getattr(plant, name)

        def counted(*args: Any, _real: Any = real, _key: str = key) -> Any:
            counts[_key] += 1
            return _real(*args)

        setattr(plant, name, counted)
    return counts


def _host_child(spec: dict[str, Any]) -> dict[str, Any]:
    """Runs in a fresh process (two versions of a model cannot share one)."""
    from fmpy.fmi2 import fmi2Real, fmi2ValueReference

    if spec.get("path_first"):
        sys.path.insert(0, spec["path_first"])
    kind, path, stop = spec["kind"], Path(spec["path"]), spec["stop"]
    counts = ({} if kind == "body" else
              _count_model_calls(path, Path(spec["unzip"]) / "counted_sources"))
    if kind == "arm2-orchestrate":
        from orchestrator.run import run_ssp
        from orchestrator.settings import RunSettings

        marks: list[float] = []

        class Clock:
            def start(self, columns: Any, info: Any) -> None: ...
            def record(self, t: float, values: Any) -> None:
                marks.append(time.perf_counter())
            def finish(self, summary: Any) -> None: ...
            def fail(self, error: Exception, summary: Any) -> None: ...

        summary = run_ssp(path, RunSettings(stop_time=stop, step_size=H), [Clock()])
        return {"us_per_step": 1e6 * (marks[-1] - marks[0]) / summary.steps,
                "steps": summary.steps, **counts}
    if kind == "arm2-fmpy-ssp":
        import fmpy.ssp.simulation as fs

        stamps: dict[str, float] = {}
        inst, free = fs.instantiate_fmu, fs.free_fmu

        def timed_instantiate(*args: Any, **kwargs: Any) -> Any:
            result = inst(*args, **kwargs)
            stamps["start"] = time.perf_counter()
            return result

        def timed_free(component: Any) -> Any:
            stamps.setdefault("end", time.perf_counter())
            return free(component)

        fs.instantiate_fmu, fs.free_fmu = timed_instantiate, timed_free
        result = fs.simulate_ssp(str(path), stop_time=stop, step_size=H)
        return {"us_per_step": 1e6 * (stamps["end"] - stamps["start"]) / len(result),
                "steps": len(result), "tilt": float(result["body.tilt"][-1]), **counts}
    model = Model(path, Path(spec["unzip"]))
    fmu = open_instance(model, {})
    try:
        comp, do_step = fmu.component, fmu.fmi2DoStep
        instants, steps = host_instants(spec["host"], stop)
        if kind == "body":
            # What a master does per step: set the 12 inputs, step, read every output.
            n_out, n_in = len(model.outputs), len(model.inputs)
            out_vrs = (fmi2ValueReference * n_out)(*model.outputs)
            out_vals = (fmi2Real * n_out)()
            in_vrs = (fmi2ValueReference * n_in)(*[vr for vr, _ in model.inputs])
            start = [value for _, value in model.inputs]
            moving = [[v + 1e-4 * math.sin(k * 1e-3 + j) for j, v in enumerate(start)]
                      for k in range(len(instants))]
            arrays = [(fmi2Real * n_in)(*values) for values in moving]
            set_real, get_real = fmu.fmi2SetReal, fmu.fmi2GetReal
            t0 = time.perf_counter()
            for t, h, values in zip(instants, steps, arrays):
                set_real(comp, in_vrs, n_in, values)
                do_step(comp, t, h, 1)
                get_real(comp, out_vrs, n_out, out_vals)
        else:
            t0 = time.perf_counter()
            for t, h in zip(instants, steps):
                do_step(comp, t, h, 1)
        seconds = time.perf_counter() - t0
    finally:
        close_instance(fmu)
    return {"us_per_step": 1e6 * seconds / len(instants), "steps": len(instants),
            "us_per_ms": 1e3 * seconds / stop, **counts}


def run_host_child(spec: dict[str, Any], attempts: int = 3) -> dict[str, Any]:
    """One variant in a fresh process. A process that dies before it reports (a rare
    heap-corruption abort inside the pythonfmu runtime, seen about once in 30 runs on
    a loaded machine) is run again; the retries are counted in ``crashes``."""
    for attempt in range(attempts):
        out = subprocess.run([sys.executable, "-m", "benchmarks.bench_fmus", "--_host_child",
                              json.dumps(spec)], capture_output=True, text=True,
                             cwd=str(Path(__file__).resolve().parent.parent))
        lines = out.stdout.strip().splitlines()
        if lines and lines[-1].startswith("{"):
            return {**json.loads(lines[-1]), "crashes": attempt}
    raise RuntimeError(f"host-time run {spec} failed ({out.returncode}):\n"
                       f"{out.stderr[-3000:]}")


def host_time(args: argparse.Namespace, tmp: Path) -> tuple[str, dict[str, Any]]:
    """The host-time benchmark: every variant in its own process, interleaved."""
    versions = {"current": build_tree(REPO, tmp / "current")}
    if args.baseline:
        tree = tmp / "baseline-tree"
        tree.mkdir()
        archive = subprocess.run(["git", "archive", args.baseline], cwd=str(REPO),
                                 capture_output=True, check=True).stdout
        with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
            tar.extractall(tree, filter="data")
        versions["baseline"] = build_tree(tree, tmp / "baseline")
    specs: dict[str, dict[str, Any]] = {}
    for version, paths in versions.items():
        first = str(tmp / "baseline-tree") if version == "baseline" else None
        for pattern in HOST_PATTERNS:
            specs[f"{version}|JointMotor|{pattern}"] = {
                "kind": "motor", "path": str(paths["JointMotor"]), "host": pattern,
                "stop": args.stop_time, "unzip": str(tmp / f"unz-{version}")}
        specs[f"{version}|BodyTilt|tick"] = {
            "kind": "body", "path": str(paths["BodyTilt"]), "host": "tick",
            "stop": args.stop_time, "unzip": str(tmp / f"unz-{version}")}
        for kind in ("arm2-orchestrate", "arm2-fmpy-ssp"):
            specs[f"{version}|{kind}"] = {"kind": kind, "path": str(paths["arm2"]),
                                          "stop": args.arm2_stop_time, "path_first": first,
                                          "unzip": str(tmp / f"unz-{version}-{kind}")}
    samples: dict[str, list[dict[str, Any]]] = {key: [] for key in specs}
    for _ in range(args.repeats):
        for key, spec in specs.items():
            samples[key].append(run_host_child(spec))
    medians = {key: {metric: median([run[metric] for run in runs]) for metric in runs[0]}
               for key, runs in samples.items()}
    return host_time_report(medians, list(versions), args), {"samples": samples,
                                                             "medians": medians}


def host_time_report(m: dict[str, dict[str, float]], versions: list[str],
                     args: argparse.Namespace) -> str:
    parts = []
    for version in versions:
        base = m[f"{version}|JointMotor|tick"]
        rows = []
        for pattern, text in HOST_PATTERNS.items():
            r = m[f"{version}|JointMotor|{pattern}"]
            rows.append([f"{pattern}: {text}", str(int(r["steps"])), fmt(r["us_per_step"]),
                         ratio(r["us_per_step"], base["us_per_step"]), fmt(r["us_per_ms"]),
                         ratio(r["us_per_ms"], base["us_per_ms"]), str(int(r["exponentials"])),
                         str(int(r.get("closed_forms", 0)))])
        parts.append(f"### JointMotor (servo, defaults), {version} sources, "
                     f"{args.stop_time:g} s\n\n" + table(
                         ["host", "steps", "µs/step", "× tick", "µs per simulated ms",
                          "× tick", "exponentials", "closed forms"], rows))
        a = m[f"{version}|arm2-orchestrate"]
        c = m[f"{version}|arm2-fmpy-ssp"]
        parts.append(f"### arm2, {version} sources, {args.arm2_stop_time:g} s at 1 ms\n\n"
                     + table(["host", "µs/step", "× orchestrate", "exponentials (4 drives)"],
                             [["orchestrate (ticks)", fmt(a["us_per_step"]), "1.00×",
                               str(int(a["exponentials"]))],
                              ["fmpy.ssp.simulate_ssp (float time)", fmt(c["us_per_step"]),
                               ratio(c["us_per_step"], a["us_per_step"]),
                               str(int(c["exponentials"]))]]))
    rows = [[version, fmt(m[f"{version}|BodyTilt|tick"]["us_per_step"])]
            for version in versions]
    if len(versions) == 2:
        rows.append(["current / baseline", ratio(m["current|BodyTilt|tick"]["us_per_step"],
                                                 m["baseline|BodyTilt|tick"]["us_per_step"])])
    parts.append("### BodyTilt per step: setReal(12 inputs) + doStep + getReal(all outputs)"
                 "\n\n" + table(["sources", "µs/step"], rows))
    return "\n\n".join(parts)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=5000, help="calls per sample (>= 2000)")
    parser.add_argument("--repeats", type=int, default=7, help="samples; the best is kept")
    parser.add_argument("--processes", type=int, default=5,
                        help="fresh processes for the instantiation figures")
    parser.add_argument("--instances", type=int, default=5, help="instances per process")
    parser.add_argument("--fmu-dir", type=Path, default=None,
                        help="use FMUs already built there instead of building them")
    parser.add_argument("--json", default=None, help="also write all samples to this file")
    parser.add_argument("--host-time", action="store_true",
                        help="run the host-time benchmark instead (see the module docstring)")
    parser.add_argument("--baseline", default=None, metavar="REV",
                        help="host-time: also measure the sources of this git revision")
    parser.add_argument("--stop-time", type=float, default=15.0,
                        help="host-time: simulated seconds of the single-FMU runs")
    parser.add_argument("--arm2-stop-time", type=float, default=5.0,
                        help="host-time: simulated seconds of the arm2 runs")
    parser.add_argument("--_child", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--_host_child", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args._child is not None:
        _child(json.loads(args._child))
        return
    if args._host_child is not None:
        sys.stdout.write(json.dumps(_host_child(json.loads(args._host_child))) + "\n")
        sys.stdout.flush()
        os._exit(0)  # measured and reported: skip the FMU runtimes' teardown
    if args.host_time:
        with tempfile.TemporaryDirectory(prefix="bench_host_time_") as tmp:
            text, payload = host_time(args, Path(tmp))
        facts = machine_facts()
        print(f"# FMU cost and host time (medians of {args.repeats} interleaved runs, "
              "each in a fresh process)\n")
        print("machine: " + ", ".join(f"{k} {v}" for k, v in facts.items()) + "\n")
        print(text)
        write_json(args.json, {"machine": facts, "settings": vars(args), **payload})
        return

    with tempfile.TemporaryDirectory(prefix="bench_fmus_") as tmp:
        tmp_path = Path(tmp)
        if args.fmu_dir is None:
            paths = build_bench_fmus(tmp_path / "fmus")
        else:
            files = {"JointMotor": "JointMotorRevolute"}
            paths = {n: args.fmu_dir / f"{files.get(n, n)}.fmu" for n in
                     ("JointMotor", "QuinticPlanner", "BodyTilt", "EmptySlave")}
        models = {name: Model(path, tmp_path / "unzipped") for name, path in paths.items()}

        inst = {name: measure_instantiation(model, args.processes, args.instances)
                for name, model in models.items()}

        runners = {}
        for case in CASES:
            for level in LEVELS:
                runners[f"{case.label}|{level}"] = (
                    lambda case=case, level=level:
                    measure_calls(models[case.fmu], case.start, level, args.steps))
        samples: dict[str, list[dict[str, float | None]]] = {k: [] for k in runners}
        for _ in range(args.repeats):
            for key, run in runners.items():
                samples[key].append(run())
        calls: dict[str, dict[str, dict[str, float | None]]] = {}
        for key, runs in samples.items():
            label, level = key.split("|")
            calls.setdefault(label, {})[level] = {
                metric: best([r[metric] for r in runs]) for metric in runs[0]}
        floors = ctypes_floor(args.steps)
        n_outputs = {n: len(m.outputs) for n, m in models.items()}
        n_inputs = {n: len(m.inputs) for n, m in models.items()}

    facts = machine_facts()
    print(f"# FMU call costs (h = {H * 1e3:g} ms, {args.steps} calls per sample, best of "
          f"{args.repeats}; instantiation: median of {args.processes} processes × "
          f"{args.instances} instances)\n")
    print("machine: " + ", ".join(f"{k} {v}" for k, v in facts.items()) + "\n")
    print(report(calls, inst, floors, n_outputs, n_inputs))
    write_json(args.json, {"machine": facts, "settings": vars(args), "calls": calls,
                           "call_samples": samples, "instantiation": inst, "floors": floors,
                           "outputs": n_outputs, "inputs": n_inputs})


if __name__ == "__main__":
    main()
