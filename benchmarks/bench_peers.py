"""``orchestrate`` against the C++ co-simulation engines on the same archive: the run and
the whole process, interleaved, on a quiet and on a loaded machine.

Tools (the archive built from the sources into a temporary folder, 15 s, the archive's
10-ms step, the same seven columns recorded every step):

* ``orchestrate``: the command line, ``orchestrate ARCHIVE --variables ... -q -o CSV``;
  its run is the run record's ``wall_seconds`` (instantiate, initialize, step);
* ``ecos``: Ecos through ecospy 0.7.2 (``EcosSimulation(ssp_path=..., step_size=0.01)``,
  ``init(parameter_set="arm2")``) and ``libcosim``: libcosim 0.11.2 through libcosimpy
  0.0.6 (``CosimExecution.from_ssp_file``), each the host program of
  :mod:`benchmarks.hosts` in its own environment; their run is the host program's time
  after its tool is imported (create the simulation, i.e. load and instantiate, then
  initialize and step, writing the CSV);
* ``fmpy.ssp``: fmpy 0.3's own SSP runner (``fmpy.ssp.simulation.simulate_ssp``) with the
  SSD's bindings given as a parameter set and one initial exchange (the workaround of
  :mod:`benchmarks.hosts`' ``fmpy-ssp-workaround``), in this environment; its run is
  timed like the engines'.

Beside the ratios, ``orchestrate``'s *FMU time*: the seconds its run spent inside the
FMUs' calls (the run record's ``component_seconds``, summed: instantiation,
initialization, the steps and the reads and writes, whose getters compute outputs).
*FMU time / tool's run* is the best ratio ``orchestrate`` could reach with a master that
cost nothing while making the same calls; every tool steps the same FMUs, so their
doSteps are common to all. And each tool's
*process CPU*: the user and system CPU seconds of its process (``getrusage`` of the
ended child), which a loaded machine's scheduler does not stretch as it stretches wall
time.

Every tool runs once per round in a fresh process, the rounds interleaved; the figures
are the medians over the rounds and the ratio of the medians ``orchestrate / tool``.
``--load N`` runs N busy processes (``python -c "while True: pass"``) during the
measurement: a loaded machine. ``--parameter-set NAME`` (``realistic``, or another set of
``ssp/arm2/parameters/``) runs every tool on an archive with that set folded into the
parameter file each component binds (:func:`with_parameter_set`): the same values for
all, as ``orchestrate --parameter-set`` applies them, for tools that apply only the
SSD's bindings. Run from the repository root::

    python -m benchmarks.bench_peers [--rounds 5] [--load 0] [--tools ecos,libcosim,fmpy.ssp]
                                     [--parameter-set realistic]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from benchmarks import hosts
from benchmarks.common import REPO

#: The columns each tool records every step (as the issue's measurement: seven).
COLUMNS = ("body.tilt", "body.tilt_cross", "body.phi", "rotation.q", "stretch.q",
           "lateral.q", "vertical.q")
#: Runs a host program after importing its tool, and prints the program's time [s].
TIMED = r'''
import importlib, json, runpy, sys, time
importlib.import_module(sys.argv[1])
script = sys.argv[2]
sys.argv = [script, *sys.argv[3:]]
start = time.perf_counter()
runpy.run_path(script, run_name="__main__")
print(json.dumps({"run_s": time.perf_counter() - start}))
'''
PEERS = {"ecos": ("ecos-ssp", "ecospy"), "libcosim": ("libcosim-ssp", "libcosimpy"),
         "fmpy.ssp": ("fmpy-ssp-workaround", "fmpy")}


SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"
for _prefix, _uri in (("ssv", SSV), ("ssc", "{http://ssp-standard.org/SSP1/SystemStructureCommon}")):
    ET.register_namespace(_prefix, _uri.strip("{}"))  # the files keep their prefixes


def with_parameter_set(archive: Path, name: str, out: Path) -> Path:
    """A copy of ``archive`` at ``out`` whose components' bound parameter files also hold
    the values of ``parameters/<name>.ssv`` (its ``instance.variable`` names, each added
    to the file the instance binds as ``variable``, replacing a value already there)."""
    with zipfile.ZipFile(archive) as source:
        members = {info.filename: source.read(info) for info in source.infolist()}
    member = f"parameters/{name}.ssv"
    if member not in members:
        raise SystemExit(f"bench_peers: {archive.name} has no {member}")
    added: dict[str, list[ET.Element]] = {}
    for parameter in ET.fromstring(members[member]).iter(f"{SSV}Parameter"):
        instance, _, variable = parameter.attrib["name"].partition(".")
        parameter.set("name", variable)
        added.setdefault(instance, []).append(parameter)
    ssd = ET.fromstring(members["SystemStructure.ssd"])
    for component in ssd.iter(f"{SSD}Component"):
        extra = added.pop(component.attrib["name"], [])
        binding = component.find(f"{SSD}ParameterBindings/{SSD}ParameterBinding")
        if not extra:
            continue
        if binding is None:
            raise SystemExit(f"bench_peers: component {component.get('name')} binds no "
                             "parameter file")
        bound = binding.attrib["source"]
        tree = ET.fromstring(members[bound])
        table = tree.find(f"{SSV}Parameters")
        for parameter in extra:
            for old in table.findall(f"{SSV}Parameter"):  # type: ignore[union-attr]
                if old.get("name") == parameter.get("name"):
                    table.remove(old)  # type: ignore[union-attr]
            table.append(parameter)  # type: ignore[union-attr]
        members[bound] = ET.tostring(tree, xml_declaration=True, encoding="UTF-8")
    if added:
        raise SystemExit(f"bench_peers: {member} names instances the archive does not "
                         f"have: {', '.join(sorted(added))}")
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as target:
        for filename, data in members.items():
            target.writestr(filename, data)
    return out


def _children_cpu() -> float:
    """CPU seconds (user + system) of this process's children that have ended so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _orchestrate(ssp: Path, work: Path) -> tuple[float, float, float, float]:
    """(process [s], run [s], process CPU [s], FMU time [s]) of one ``orchestrate``
    run."""
    out = work / "orchestrate.csv"
    command = [str(Path(sys.executable).with_name("orchestrate")), str(ssp), "--variables",
               ",".join(COLUMNS), "-q", "-o", str(out)]
    cpu, start = _children_cpu(), time.perf_counter()
    subprocess.run(command, cwd=work, check=True, capture_output=True)
    process, cpu = time.perf_counter() - start, _children_cpu() - cpu
    record = json.loads(out.with_suffix(".run.json").read_text())
    return process, record["wall_seconds"], cpu, sum(record["component_seconds"].values())


def _peer(name: str, ssp: Path, work: Path, cache: Path | None
          ) -> tuple[float, float, float]:
    """(process [s], run [s], process CPU [s]) of one run of the peer ``name``."""
    host_name, module = PEERS[name]
    host = hosts.HOSTS[host_name]
    python = hosts.env_python(hosts.ENVIRONMENTS[host.env], cache)
    script, timed = work / f"{name}.py", work / f"{name}_timed.py"
    script.write_text(host.program)
    timed.write_text(TIMED)
    environ = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    if host.env == "repository":
        environ["PYTHONPATH"] = str(REPO)
    command = [str(python), str(timed), module, str(script), str(ssp), repr(hosts.H),
               repr(hosts.STOP), str(work / f"{name}.csv"), *host.args, *COLUMNS]
    cpu, start = _children_cpu(), time.perf_counter()
    done = subprocess.run(command, cwd=work, env=environ, capture_output=True, text=True)
    process, cpu = time.perf_counter() - start, _children_cpu() - cpu
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if not lines:
        raise RuntimeError(f"{name}: {(done.stderr or done.stdout).strip()[-300:]}")
    return process, json.loads(lines[-1])["run_s"], cpu


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--load", type=int, default=0, help="busy processes beside")
    parser.add_argument("--tools", default="ecos,libcosim,fmpy.ssp")
    parser.add_argument("--venvs", type=Path, default=None)
    parser.add_argument("--parameter-set", default=None,
                        help="a set of ssp/arm2/parameters/ folded into the archive")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    peers = [t for t in args.tools.split(",") if t]
    unknown = [t for t in peers if t not in PEERS]
    if unknown:
        print(f"bench_peers: unknown tool {unknown[0]!r} (of {', '.join(PEERS)})",
              file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory(prefix="bench_peers_") as tmp:
        work = Path(tmp)
        from arm2.build import build_ssp

        ssp = build_ssp(work / "arm2.ssp")
        if args.parameter_set:
            ssp = with_parameter_set(ssp, args.parameter_set,
                                     work / f"arm2-{args.parameter_set}.ssp")
        busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
                for _ in range(args.load)]
        samples: dict[str, list[tuple[float, ...]]] = {t: [] for t in ["orchestrate", *peers]}
        try:
            _orchestrate(ssp, work)  # warm-up: bytecode, page cache
            for name in peers:
                _peer(name, ssp, work, args.venvs)
            for _ in range(args.rounds):
                samples["orchestrate"].append(_orchestrate(ssp, work))
                for name in peers:
                    samples[name].append(_peer(name, ssp, work, args.venvs))
        finally:
            for process in busy:
                process.kill()
    median = {t: tuple(statistics.median(p[k] for p in s) for k in range(3))
              for t, s in samples.items()}
    fmu_time = statistics.median(p[3] for p in samples["orchestrate"])
    print(f"# orchestrate and its peers, {args.rounds} interleaved rounds, load {args.load} "
          f"(nproc {os.cpu_count()}), parameters: {args.parameter_set or 'the archive'}")
    print("| tool | process median [s] | run median [s] | process CPU median [s] | "
          "orchestrate / tool, process | run | process CPU | FMU time / run |")
    print("|---|---|---|---|---|---|---|---|")
    base = median["orchestrate"]
    for tool, (process, run, cpu) in median.items():
        print(f"| {tool} | {process:.3f} | {run:.3f} | {cpu:.3f} | {base[0] / process:.2f} | "
              f"{base[1] / run:.2f} | {base[2] / cpu:.2f} | {fmu_time / run:.2f} |")
    print(f"orchestrate's FMU time (inside the FMUs' calls), median: {fmu_time:.3f} s")
    if args.json is not None:
        args.json.write_text(json.dumps({"load": args.load,
                                         "parameter_set": args.parameter_set,
                                         "samples": samples,
                                         "median": median, "fmu_seconds": fmu_time},
                                        indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
