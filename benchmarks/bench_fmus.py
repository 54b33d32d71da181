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
"""

from __future__ import annotations

import argparse
import ctypes
import json
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if __package__ in (None, ""):  # run as a script
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import (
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
LEVELS = ("fmpy", "wrapper", "pointer")
LEVEL_TITLES = {
    "fmpy": "FMU2Slave API",
    "wrapper": "fmu.fmi2*(…) + preallocated arrays",
    "pointer": "bare ctypes pointer + preallocated arrays",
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

def measure_calls(model: Model, start: dict[str, Any], level: str, steps: int,
                  warmup: int = 50) -> dict[str, float | None]:
    """µs per call of doStep, getReal (all outputs, one output) and setReal (all inputs)
    at one call level, on a fresh instance."""
    from fmpy.fmi2 import fmi2Real, fmi2ValueReference

    fmu = open_instance(model, start)
    try:
        comp = fmu.component
        times = [i * H for i in range(warmup + steps)]
        out_list = list(model.outputs)
        n_out = len(out_list)
        out_vrs = (fmi2ValueReference * n_out)(*out_list)
        out_vals = (fmi2Real * n_out)()
        one_vrs = (fmi2ValueReference * 1)(out_list[0])
        one_vals = (fmi2Real * 1)()
        in_list = [vr for vr, _ in model.inputs]
        in_start = [start.get(_name_of(model, vr), value) for vr, value in model.inputs]
        n_in = len(in_list)
        in_vrs = (fmi2ValueReference * n_in)(*in_list)
        in_vals = (fmi2Real * n_in)(*in_start)
        result: dict[str, float | None] = {}

        if level == "fmpy":
            do_step, get_real, set_real = fmu.doStep, fmu.getReal, fmu.setReal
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
        else:
            if level == "wrapper":
                do_step, get_real, set_real = fmu.fmi2DoStep, fmu.fmi2GetReal, fmu.fmi2SetReal
            else:  # the ctypes function pointers fmpy loaded, without its status check
                functions = fmu._functions
                do_step = functions["fmi2DoStep"]
                get_real = functions["fmi2GetReal"]
                set_real = functions["fmi2SetReal"]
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
        for level in LEVELS:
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
        for level in LEVELS:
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
    parts.append(f"Floors on this machine: an empty Python `for` iteration "
                 f"{floors['loop'] * 1e3:.0f} ns; a ctypes call into libc `labs` "
                 f"{floors['ctypes']:.2f} µs.")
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
    parser.add_argument("--_child", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args._child is not None:
        _child(json.loads(args._child))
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
