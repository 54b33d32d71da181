"""Third-party hosts on the current arm2 archive and on its exported single FMU: the
host table of README.md and docs/third-party-tools.md, measured.

Run from the repository root::

    python -m benchmarks.hosts                         # every host
    python -m benchmarks.hosts --hosts ecos-ssp,ecos-fmu --venvs /tmp/hosts

It builds the archive from ssp/arm2 and the FMU sources into a temporary folder
(never into ``build/`` or ``ssp/arm2.ssp``), exports it as one FMU
(``orchestrator.export.export_fmu``, as ``orchestrate export``), runs ``orchestrate``
on the archive as the reference (Jacobi at the archive's 10 ms, 15 s), then each host
in a subprocess with the Python of the host's own virtual environment, and prints one
JSON line per host: the values at the stop time, the largest deviation from
``orchestrate`` over the run and at the stop time of ``body.tilt`` and
``body.tilt_cross`` [deg], at every time both have, and the host's wall time (its
process, start and FMU loading included), or the host's exact failure. A host process
that ends abnormally after writing its whole result keeps its figures, with ``exit``
and ``exit_error`` beside them.

Virtual environments are made once and reused, in ``--venvs`` (default
``$ARM2_HOSTS_DIR``, else ``build/hosts/``): one per tool, holding nothing but the
tool's pinned packages. ``<NAME>_PYTHON`` (``ECOS_PYTHON``, ``FMIPP_PYTHON``, ...)
names a Python to use instead. A tool whose pins this interpreter already has (fmpy,
libcosimpy of the ``test`` extra) runs with this interpreter. What a tool needs beyond
``pip install`` is in its ``needs`` line; the system packages (Debian 12) are not
installed by this script.

A host program is a small script run as ``python SCRIPT TARGET H STOP OUT NAME...``
(TARGET the ``.ssp`` or ``.fmu``, H the host step [s], NAME ``instance.variable``): it
writes the CSV ``OUT`` (``time`` and the NAME columns) and, optionally, ``OUT.json``
with notes; it exits non-zero with its failure as the last line of stderr. The
programs use only the standard library and their tool, so they run in any
environment (``tests/orchestrator/export/test_export.py`` runs some of them in an isolated
interpreter),
but fmpy.ssp's, which runs the workaround of benchmarks/bench_orchestrator.py.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import sysconfig
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

from benchmarks.common import REPO

STOP = 15.0  # the archive's stop time [s]
H = 0.01  # the archive's communication step [s]
CHECKED = ("body.tilt", "body.tilt_cross")  # deviations reported [deg]
VALUES = ("body.tilt", "body.tilt_cross", "body.phi", "rotation.q")  # values at STOP
CACHE_ENV = "ARM2_HOSTS_DIR"
#: two times are the same point when they differ by less than this [s]: a host's
#: accumulated floating-point time (Ecos: 14.999999999999725 s after 1500 steps)
SAME_TIME = 1e-6


class HostUnavailable(RuntimeError):
    """The host's environment cannot be made on this machine (the message says why)."""


# -- environments -------------------------------------------------------------------------

@dataclass(frozen=True)
class Environment:
    """A virtual environment of one tool.

    Parameters
    ----------
    name : str
        Folder name under the cache and the ``<NAME>_PYTHON`` variable.
    requirements : tuple of str
        Pinned pip requirements; empty for this interpreter (the repository's own).
    system : str
        What the machine needs beyond pip (shown when the install fails).
    install : callable, optional
        ``install(python, folder)`` instead of ``pip install requirements``.
    """

    name: str
    requirements: tuple[str, ...] = ()
    system: str = ""
    install: Callable[[Path, Path], None] | None = None


def _pins_installed(requirements: Sequence[str]) -> bool:
    """True when this interpreter has every ``name==version`` of ``requirements``."""
    for text in requirements:
        name, _, version = text.partition("==")
        try:
            if not version or metadata.version(name) != version:
                return False
        except metadata.PackageNotFoundError:
            return False
    return True


def cache_dir(given: Path | None = None) -> Path:
    """The folder of the hosts' virtual environments: ``given``, ``$ARM2_HOSTS_DIR``,
    else ``build/hosts`` of the repository."""
    if given is not None:
        return given
    return Path(os.environ.get(CACHE_ENV) or REPO / "build" / "hosts")


def _run_checked(command: Sequence[str], what: str, timeout: float = 1200) -> None:
    done = subprocess.run(list(command), capture_output=True, text=True, timeout=timeout)
    if done.returncode != 0:
        lines = [line for line in (done.stderr or done.stdout).strip().splitlines()
                 if not line.startswith("WARNING: Location")]
        raise HostUnavailable(f"{what} failed: {lines[-1] if lines else done.returncode}")


def env_python(env: Environment, cache: Path | None = None) -> Path:
    """A Python of ``env``: ``$<NAME>_PYTHON``, this interpreter when it has the pins,
    else the cached virtual environment, made (``pip install``) when missing.

    Raises
    ------
    HostUnavailable
        The environment cannot be made (pip's last line, with ``env.system``).
    """
    given = os.environ.get(f"{env.name.upper().replace('-', '_')}_PYTHON")
    if given:
        return Path(given)
    if not env.requirements or (env.install is None and _pins_installed(env.requirements)):
        return Path(sys.executable)
    folder = cache_dir(cache) / env.name
    python = folder / "bin" / "python"
    stamp = folder / "installed.txt"
    wanted = "\n".join(env.requirements) + "\n"
    if python.exists() and stamp.exists() and stamp.read_text() == wanted:
        return python
    base = getattr(sys, "_base_executable", sys.executable)
    try:
        _run_checked([base, "-m", "venv", "--clear", str(folder)], "python -m venv")
        if env.install is not None:
            env.install(python, folder)
        else:
            _run_checked([str(python), "-m", "pip", "install", "-q", *env.requirements],
                         f"pip install {' '.join(env.requirements)}")
    except HostUnavailable as error:
        hint = f" (needs {env.system})" if env.system else ""
        raise HostUnavailable(f"{error}{hint}") from None
    stamp.write_text(wanted)
    return python


def _install_fmipp(python: Path, folder: Path) -> None:
    """fmipp 2.1.0 has no wheel: its sdist is built with SWIG against Boost, and with
    SUNDIALS' CVODE, whose API of SUNDIALS >= 6 (Debian 12's) it predates. The
    co-simulation import does not use CVODE: build without it (``USE_SUNDIALS`` off)."""
    import tarfile

    source = folder / "src"
    _run_checked([str(python), "-m", "pip", "download", "-q", "--no-deps", "--no-binary",
                  ":all:", "fmipp==2.1.0", "-d", str(source)], "pip download fmipp==2.1.0")
    with tarfile.open(source / "fmipp-2.1.0.tar.gz") as archive:
        archive.extractall(source, filter="data")
    setup = source / "fmipp-2.1.0" / "setup.py"
    text = setup.read_text()
    patched = (text.replace("    ( 'USE_SUNDIALS', None ),\n", "")
               .replace(", '-DUSE_SUNDIALS'", "")
               .replace(",\n    '-lsundials_cvode',\n    '-lsundials_nvecserial'", ""))
    if patched == text or "SUNDIALS'" in patched.replace("SUNDIALS_LICENSE", ""):
        raise HostUnavailable("fmipp 2.1.0's setup.py is not the one this patch knows")
    setup.write_text(patched)
    _run_checked([str(python), "-m", "pip", "install", "-q", str(setup.parent)],
                 "pip install fmipp 2.1.0 (without SUNDIALS)")


def _wheel_only(python: Path, folder: Path) -> None:
    """OMSimulator's PyPI release is a small sdist whose build step downloads the
    binaries from OpenModelica's own servers: install it only from a wheel."""
    _run_checked([str(python), "-m", "pip", "install", "-q", "--only-binary", ":all:",
                  "OMSimulator==3.0.0.post198"], "pip install --only-binary :all: OMSimulator")


ENVIRONMENTS = {env.name: env for env in (
    Environment("repository"),  # this interpreter with the repository on sys.path
    Environment("fmpy", ("fmpy==0.3.32",)),
    Environment("libcosim", ("libcosimpy==0.0.6",)),
    Environment("ecos", ("ecospy==0.7.2",), system="libtbb.so.12: apt-get install libtbb12"),
    Environment("fmipp", ("fmipp==2.1.0",), install=_install_fmipp,
                system="a C++ compiler, SWIG and Boost: apt-get install g++ swig "
                       "libboost-dev libboost-filesystem-dev libboost-system-dev"),
    Environment("fmu-manipulation-toolbox", ("fmu-manipulation-toolbox==2.0", "fmpy==0.3.32")),
    Environment("cofmupy", ("cofmupy==1.0.0",)),
    Environment("omsimulator", ("OMSimulator==3.0.0.post198",), install=_wheel_only,
                system="a wheel for this platform (PyPI has only the sdist, whose build "
                       "downloads binaries from outside PyPI)"),
)}


# -- host programs --------------------------------------------------------------------------

#: Shared by the host programs that read the archive themselves (standard library only).
SSD_READER = r'''
import csv, json, sys, time, zipfile
import xml.etree.ElementTree as ET

SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSV = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"


def read_system(archive, folder):
    """Components {name: unpacked FMU path}, connections [(a, var, b, var)] and each
    component's bindings {name: [(var, type, text)]} of an SSP archive's SSD."""
    with zipfile.ZipFile(archive) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
        components, bindings = {}, {}
        for comp in root.iter(SSD + "Component"):
            name, source = comp.get("name"), comp.get("source")
            components[name] = zf.extract(source, folder)
            bindings[name] = []
            for binding in comp.iter(SSD + "ParameterBinding"):
                ssv = ET.fromstring(zf.read(binding.get("source")))
                for par in ssv.iter(SSV + "Parameter"):
                    (typed,) = list(par)
                    bindings[name].append((par.get("name"), typed.tag.split("}")[1],
                                           typed.get("value")))
    connections = [(c.get("startElement"), c.get("startConnector"), c.get("endElement"),
                    c.get("endConnector")) for c in root.iter(SSD + "Connection")]
    return components, connections, bindings


def read_target(target, folder, names):
    """read_system of an archive, or the single FMU ``target`` as component "system";
    with (component, variable) of every NAME."""
    if target.endswith(".ssp"):
        components, connections, bindings = read_system(target, folder)
        return components, connections, bindings, [tuple(n.split(".", 1)) for n in names]
    return {"system": target}, [], {"system": []}, [("system", n) for n in names]


def write_rows(out, names, rows, notes=None):
    with open(out, "w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["time", *names])
        writer.writerows([repr(float(v)) for v in row] for row in rows)
    if notes:
        with open(out + ".json", "w") as stream:
            json.dump(notes, stream)
'''

#: libcosim: the archive with ``from_ssp_file`` (no step: the annotation's), the FMU
#: as the one slave "system"; a time-series observer on every NAME.
LIBCOSIM = r'''
import csv, sys
from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

target, h, stop, out = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
names = sys.argv[5:]
log_output_level(CosimLogLevel.WARNING)  # its default (debug) prints FMI Library chatter
if target.endswith(".ssp"):
    execution = CosimExecution.from_ssp_file(target)  # the step of the annotation
    slaves = {s.name.decode(): s.index for s in execution.slave_infos()}
    places = [(slaves[n.split(".", 1)[0]], n.split(".", 1)[1]) for n in names]
else:
    execution = CosimExecution.from_step_size(step_size=round(h * 1e9))
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=target, instance_name="system"))
    places = [(index, n) for n in names]
refs = {}
for index in {i for i, _ in places}:
    refs.update({(index, v.name.decode()): v.reference
                 for v in execution.slave_variables(index)})
observer = CosimObserver.create_time_series(buffer_size=1_000_000)
execution.add_observer(observer)
for index, var in places:
    observer.start_time_series(index, refs[index, var], CosimVariableType.REAL)
if not execution.simulate_until(round(stop * 1e9)):
    raise SystemExit("simulate_until failed")
steps = round(stop / h)
columns = []
for index, var in places:
    found = {}
    # overlapping reads: a read from step 0 may miss its last sample
    for first in [*range(0, steps + 1, 400), max(steps - 1, 1)]:
        times, numbers, values = observer.time_series_real_samples(
            index, refs[index, var], from_step=first, sample_count=500)
        found.update({n: (t, v) for t, n, v in zip(times, numbers, values)})
    columns.append([found[n] for n in sorted(found)])
with open(out, "w", newline="") as stream:
    writer = csv.writer(stream)
    writer.writerow(["time", *names])
    for row in zip(*columns):
        writer.writerow([repr(row[0][0] / 1e9), *(repr(v) for _, v in row)])
'''

#: Ecos through ecospy: the archive with the step passed and the set named "arm2" (its
#: six component-level sets carry that name), the FMU as the one model "system".
ECOS = r'''
import csv, sys
from ecospy import EcosSimulation
from ecospy.EcosSimulationStructure import EcosSimulationStructure

target, h, stop, out = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
names = sys.argv[5:]
if target.endswith(".ssp"):
    simulation = EcosSimulation(ssp_path=target, step_size=h)
    keys = [n.replace(".", "::", 1) for n in names]
    parameter_set = "arm2"
else:
    structure = EcosSimulationStructure()
    structure.add_model("system", target)
    simulation = EcosSimulation(structure=structure, step_size=h)
    keys = [f"system::{n}" for n in names]
    parameter_set = None
with simulation as sim, open(out, "w", newline="") as stream:
    writer = csv.writer(stream)
    writer.writerow(["time", *names])
    sim.init(parameter_set=parameter_set) if parameter_set else sim.init()
    for step in range(round(stop / h) + 1):
        if step:
            sim.step()
        writer.writerow([repr(sim.get_time()), *(repr(sim.get_real(k)) for k in keys)])
    sim.terminate()
'''

#: The ``ecos`` program of the ecospy wheel (``ecospy/binaries/ecos``, installed without
#: its execute bit): made executable, run once without and once with libpython
#: preloaded; its CSV (every variable, 6 decimals) is the result.
ECOS_CLI = SSD_READER + r'''
import os, shutil, stat, subprocess, sysconfig
from pathlib import Path
import ecospy

target, h, stop, out = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
names = sys.argv[5:]
program = Path(ecospy.__file__).parent / "binaries" / "ecos"
notes = {"was executable": bool(program.stat().st_mode & stat.S_IXUSR)}
program.chmod(program.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
libpython = Path(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY"))
work = Path(out).parent / "ecos-cli"
work.mkdir(exist_ok=True)
command = [str(program), "simulate", "--path", str(Path(target).resolve()), "--stepSize",
           repr(h), "--stopTime", repr(stop)]
if target.endswith(".ssp"):
    command += ["--parameterSet", "arm2"]
env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "LD_LIBRARY_PATH")}
bare = subprocess.run(command, cwd=work, env=env, capture_output=True, text=True)
notes["without LD_PRELOAD"] = (f"exit {bare.returncode}, {len(bare.stdout + bare.stderr)} "
                               f"bytes of output, {len(list(work.glob('*.csv')))} CSV")
done = subprocess.run(command, cwd=work, env={**env, "LD_PRELOAD": str(libpython)},
                      capture_output=True, text=True)
if done.returncode != 0:
    raise SystemExit(f"ecos simulate with LD_PRELOAD={libpython}: exit {done.returncode}")
(written,) = list(work.glob("*.csv"))
with open(written, newline="") as stream:
    rows = list(csv.reader(stream))
header = [c.strip() for c in rows[0]]
# the archive's columns are instance::variable, the FMU's one instance is "instance"
key = (lambda n: n.replace(".", "::", 1)) if target.endswith(".ssp") else (
    lambda n: f"instance::{n}")
columns = [header.index("time"), *(header.index(f"{key(n)}[REAL]") for n in names)]
notes["LD_PRELOAD"] = str(libpython)
notes["digits"] = rows[-1][columns[1]].strip()
write_rows(out, names, [[float(row[k]) for k in columns] for row in rows[1:]], notes)
'''

#: ``fmpy simulate`` on one FMU (fmpy's own command line).
FMPY_SIMULATE = r'''
import sys
from fmpy.cli import main
fmu, h, stop, out = sys.argv[1:5]
sys.argv = ["fmpy", "simulate", fmu, "--stop-time", stop, "--output-interval", h,
            "--output-file", out, "--output-variables", *sys.argv[5:]]
sys.exit(main())
'''

#: fmpy.ssp's ``simulate_ssp`` as it is, or with the workaround of
#: benchmarks/bench_orchestrator.py (the SSD's bindings as ``parameter_set``, one
#: initial exchange through fmpy's hooks). Its rows are stamped with the step's start.
FMPY_SSP = r'''
import sys
from pathlib import Path
import benchmarks.bench_orchestrator as bench

target, h, stop, out = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
workaround, names = sys.argv[5] == "workaround", sys.argv[6:]
bench.H = h
pset = bench.ssd_parameter_set(Path(target))[0] if workaround else None
_, _, result = bench.run_fmpy_ssp(Path(target), stop, parameter_set=pset,
                                  initial_exchange=workaround)
with open(out, "w") as stream:
    stream.write(",".join(["time", *names]) + "\n")
    for row in result:
        stream.write(",".join([repr(float(row["time"]) + h),
                               *(repr(float(row[n])) for n in names)]) + "\n")
'''

#: fmipp (FMI++): no SSP reader and no master for a system, so a small Jacobi master of
#: its own. Its ``initialize`` is enter and exit initialization mode in one call, so
#: the connected inputs are set before it: a first pass initializes the instances in
#: the SSD's order, each given the initialized outputs of those before it; a second set
#: of instances then starts with every input at the first pass's value. Each step sets
#: every input from the outputs of the step's start.
FMIPP = SSD_READER + r"""
import gc, re, tempfile
from pathlib import Path
import fmipp

target, h, stop, out = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
names = sys.argv[5:]
folder = tempfile.mkdtemp(prefix="fmipp_")
components, connections, bindings, places = read_target(target, folder, names)
unpacked = {}
for name, path in components.items():
    with zipfile.ZipFile(path) as zf:
        identifier = re.search(r'modelIdentifier="([^"]+)"',
                               zf.read("modelDescription.xml").decode()).group(1)
        zf.extractall(f"{folder}/{name}")
    unpacked[name] = (Path(folder, name).resolve().as_uri(), identifier)


def checked(status, what):
    if status != fmipp.statusOK:
        raise SystemExit(f"{what}: status {status}")


def start(inputs):
    units = {}
    for name in components:
        uri, identifier = unpacked[name]
        fmu = fmipp.FMUCoSimulationV2(uri, identifier, False, 1e-9)
        checked(fmu.instantiate(name, 0.0, False, False), f"{name}: instantiate")
        for var, kind, text in bindings[name]:
            setter = {"Real": lambda v, t: fmu.setRealValue(v, float(t)),
                      "Integer": lambda v, t: fmu.setIntegerValue(v, int(t)),
                      "Boolean": lambda v, t: fmu.setBooleanValue(v, t.lower() == "true"),
                      "String": lambda v, t: fmu.setStringValue(v, t)}[kind]
            checked(setter(var, text), f"{name}.{var}: set")
        for a, va, b, vb in connections:
            if b == name:
                value = units[a].getRealValue(va) if a in units else inputs.get((b, vb))
                if value is not None:
                    checked(fmu.setRealValue(vb, value), f"{b}.{vb}: set")
        checked(fmu.initialize(0.0, True, stop), f"{name}: initialize")
        units[name] = fmu
    return units


first = start({})
# the first pass stays as it is: fmipp's terminate() or release of an instance while
# another instance of the same FMU is in use ends the process (SIGSEGV)
units = start({(b, vb): first[a].getRealValue(va) for a, va, b, vb in connections})


def read():
    return [units[n].getRealValue(v) for n, v in places]


rows, t = [[0.0, *read()]], 0.0
for k in range(round(stop / h)):
    values = [units[a].getRealValue(va) for a, va, _, _ in connections]
    for (_, _, b, vb), value in zip(connections, values):
        units[b].setRealValue(vb, value)
    for name, fmu in units.items():
        checked(fmu.doStep(t, h, True), f"{name}: doStep at {t:g} s")
    t = (k + 1) * h
    rows.append([t, *read()])
write_rows(out, names, rows)
# released here, not at the interpreter's exit (a release then crashes the exported
# FMU, whose runtime is Python), and without terminate(): fmipp's terminate() before
# the release ends the process with SIGSEGV
units.clear()
first.clear()
gc.collect()
"""

#: fmu-manipulation-toolbox: a container FMU (``fmucontainer``), run by fmpy. From the
#: .ssp it is built as the toolbox reads it; "json" builds it from a description
#: written from the SSD (every connection, the bindings but the Strings, NAME as
#: outputs), the FMU as the one FMU of a container.
FMT = SSD_READER + r'''
import shutil, subprocess
from pathlib import Path
from fmpy import read_model_description, simulate_fmu

target, h, stop, out = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
mode, names = sys.argv[5], sys.argv[6:]
work = Path(out).parent / "fmt"
shutil.rmtree(work, ignore_errors=True)
work.mkdir()
tool = str(Path(sys.executable).with_name("fmucontainer"))
notes = {}


def build(description):
    done = subprocess.run([tool, "-container", f"{description}:{h!r}", "-fmu-directory",
                           str(work)], capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"fmucontainer: {done.stdout.strip().splitlines()[-1:]}")
    built = work / (Path(description).stem + ".fmu")
    return built, read_model_description(str(built))


if mode == "ssp":
    shutil.copy(target, work / "arm2.ssp")
    built, md = build("arm2.ssp")
    kinds = [v.causality for v in md.modelVariables]
    raise SystemExit(f"the container built from the .ssp has {kinds.count('output')} outputs "
                     f"and {kinds.count('parameter')} parameters ({kinds.count('local')} locals):"
                     " every parameter binding dropped, nothing to read")
value = {"Real": float, "Integer": int, "Boolean": lambda t: t.lower() == "true"}
if target.endswith(".ssp"):
    components, connections, bindings = read_system(target, str(work))
    fmus = {f"{n}.fmu": Path(p).relative_to(work).as_posix() for n, p in components.items()}
    strings = [[f"{n}.fmu", v, t] for n in bindings for v, k, t in bindings[n]
               if k == "String"]
    description = {
        "name": "arm2.fmu", "step_size": h, "auto_link": False, "auto_input": False,
        "auto_output": False, "fmu": list(fmus), "path": fmus,
        "link": [[f"{a}.fmu", va, f"{b}.fmu", vb] for a, va, b, vb in connections],
        "start": [[f"{n}.fmu", v, value[k](t)] for n in bindings for v, k, t in bindings[n]
                  if k != "String"],
        # exposed as result.NAME: the container names the locals of links INSTANCE.VAR
        "output": [[f"{n.split('.', 1)[0]}.fmu", n.split(".", 1)[1], f"result.{n}"]
                   for n in names]}
    notes["String bindings dropped"] = len(strings)
    with_strings = dict(description, start=description["start"] + strings)
    (work / "strings.json").write_text(json.dumps(dict(with_strings, name="strings.fmu")))
    try:
        built, _ = build("strings.json")
        simulate_fmu(str(built), stop_time=10 * h, output_interval=h)
        notes["with the String bindings"] = "runs"
    except BaseException as error:  # the failure is what is noted
        notes["with the String bindings"] = f"{type(error).__name__}: {error}"[:300]
else:
    shutil.copy(target, work / "system.fmu")
    description = {"name": "arm2.fmu", "step_size": h, "auto_link": False,
                   "auto_input": False, "auto_output": False, "fmu": ["system.fmu"],
                   "output": [["system.fmu", n, f"result.{n}"] for n in names]}
(work / "arm2.json").write_text(json.dumps(description))
built, _ = build("arm2.json")
columns = [f"result.{n}" for n in names]
result = simulate_fmu(str(built), stop_time=stop, output_interval=h, output=columns)
write_rows(out, names, [[row["time"], *(row[c] for c in columns)] for row in result], notes)
'''

#: cofmupy: a configuration written from the SSD (every FMU with its bindings as
#: "initialization", every connection), Jacobi, stepped by its Coordinator.
COFMUPY = SSD_READER + r'''
import tempfile
from pathlib import Path
from cofmupy import Coordinator

target, h, stop, out = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
names = sys.argv[5:]
folder = tempfile.mkdtemp(prefix="cofmupy_")
components, connections, bindings, places = read_target(target, folder, names)
value = {"Real": float, "Integer": int, "Boolean": lambda t: t.lower() == "true",
         "String": str}


def configure(kinds):
    """The configuration with the bindings of ``kinds`` as initialization values."""
    path = Path(folder) / "config.json"
    path.write_text(json.dumps({
        "fmus": [{"id": n, "path": str(Path(p).resolve()),
                  "initialization": {v: value[k](t) for v, k, t in bindings[n] if k in kinds}}
                 for n, p in components.items()],
        "connections": [{"source": {"id": a, "variable": va, "type": "fmu"},
                         "target": [{"id": b, "variable": vb, "type": "fmu"}]}
                        for a, va, b, vb in connections],
        "cosim_method": "jacobi"}))
    return str(path)


def run(kinds, steps):
    coordinator = Coordinator()
    try:
        coordinator.start(conf_path=configure(kinds))
    except BaseException as error:
        raise RuntimeError(f"start: {type(error).__name__}: {error}") from None
    rows = []
    for k in range(steps):
        try:
            coordinator.do_step(h)
        except BaseException as error:
            raise RuntimeError(f"step {k + 1} (t = {k * h:g} s): {type(error).__name__}: "
                               f"{error}") from None
        rows.append([(k + 1) * h, *(coordinator.get_variable(p)[0] for p in places)])
    return rows


notes = {}
if any(k != "Real" for b in bindings.values() for _, k, _ in b):
    try:  # what the non-Real bindings cost: the run without them
        run({"Real"}, 2)
        notes["with the Real bindings only"] = "runs"
    except RuntimeError as error:
        notes["with the Real bindings only"] = str(error)
try:
    rows = run({"Real", "Integer", "Boolean", "String"}, round(stop / h))
except RuntimeError as error:
    with open(out + ".json", "w") as stream:  # the notes of the failure
        json.dump(notes, stream)
    raise SystemExit(str(error))
write_rows(out, names, rows, notes)
'''


# -- hosts ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Host:
    """One tool run on one target.

    Parameters
    ----------
    name : str
        The ``--hosts`` name.
    target : str
        ``"ssp"`` (the archive) or ``"fmu"`` (the exported single FMU).
    env : str
        Key of :data:`ENVIRONMENTS`.
    program : str
        The host program's text (see the module docstring).
    needs : str
        What the host needs beyond ``pip install`` of its environment.
    args : tuple of str
        Extra arguments after OUT, before the names.
    """

    name: str
    target: str
    env: str
    program: str
    needs: str
    args: tuple[str, ...] = field(default=())


HOSTS = {host.name: host for host in (
    Host("libcosim-ssp", "ssp", "libcosim", LIBCOSIM,
         "nothing: from_ssp_file takes the 10-ms step of the annotation and every binding"),
    Host("libcosim-fmu", "fmu", "libcosim", LIBCOSIM, "nothing (the step is the host's)"),
    Host("ecos-ssp", "ssp", "ecos", ECOS,
         "libtbb12; the step passed, step_size=1e-2; the set named, init(parameter_set='arm2')"),
    Host("ecos-fmu", "fmu", "ecos", ECOS, "libtbb12; the step passed; no set"),
    Host("ecos-cli-ssp", "ssp", "ecos", ECOS_CLI,
         "libtbb12; chmod +x of ecospy/binaries/ecos; LD_PRELOAD of libpython3.11.so; "
         "--stepSize 0.01 --parameterSet arm2"),
    Host("ecos-cli-fmu", "fmu", "ecos", ECOS_CLI,
         "libtbb12; chmod +x of ecospy/binaries/ecos; LD_PRELOAD of libpython3.11.so"),
    Host("fmpy-fmu", "fmu", "fmpy", FMPY_SIMULATE, "nothing (fmpy simulate)"),
    Host("fmpy-ssp", "ssp", "repository", FMPY_SSP, "as it is: nothing", ("plain",)),
    Host("fmpy-ssp-workaround", "ssp", "repository", FMPY_SSP,
         "the SSD's bindings as parameter_set and an initial exchange "
         "(benchmarks/bench_orchestrator.py)", ("workaround",)),
    Host("fmipp-ssp", "ssp", "fmipp", FMIPP,
         "the sdist built without SUNDIALS (g++, swig, Boost); a master of its own"),
    Host("fmipp-fmu", "fmu", "fmipp", FMIPP,
         "the sdist built without SUNDIALS (g++, swig, Boost); a loop of its own"),
    Host("fmt-ssp", "ssp", "fmu-manipulation-toolbox", FMT, "fmucontainer -container arm2.ssp",
         ("ssp",)),
    Host("fmt-json", "ssp", "fmu-manipulation-toolbox", FMT,
         "a JSON description written from the SSD, the planner's String bindings dropped; "
         "fmpy to run the container", ("json",)),
    Host("fmt-fmu", "fmu", "fmu-manipulation-toolbox", FMT,
         "a JSON description naming the outputs; fmpy to run the container", ("json",)),
    Host("cofmupy-ssp", "ssp", "cofmupy", COFMUPY,
         "a configuration written from the SSD"),
    Host("cofmupy-fmu", "fmu", "cofmupy", COFMUPY, "a configuration of the one FMU"),
    Host("omsimulator-ssp", "ssp", "omsimulator",
         "raise SystemExit('no host program: OMSimulator never installed here')",
         "a wheel for this platform"),
)}


# -- the run --------------------------------------------------------------------------------

def read_columns(path: Path) -> dict[str, list[float]]:
    """A result CSV as float columns by name (True/False as 1/0)."""
    with open(path, newline="") as stream:
        rows = list(csv.reader(stream))
    header = [name.strip().strip('"') for name in rows[0]]

    def number(text: str) -> float:
        lowered = text.strip().lower()
        return float(lowered == "true") if lowered in ("true", "false") else float(text)

    return {name: [number(row[k]) for row in rows[1:]] for k, name in enumerate(header)}


def deviations(result: dict[str, Sequence[float]], reference: dict[str, Sequence[float]],
               stop: float, names: Sequence[str] = CHECKED) -> dict[str, Any]:
    """The largest |result - reference| of each of ``names`` over the times both have
    (to :data:`SAME_TIME`) and at ``stop``, and the number of shared times.

    Returns
    -------
    dict
        ``{"rows": int, "shared": int, "max": {name: float}, "max_at": {name: time},
        "at_stop": {name: float}}``
    """
    import numpy as np

    ref_time = np.asarray(reference["time"])
    time_ = np.asarray(result["time"])
    index = np.clip(np.searchsorted(ref_time, time_ - SAME_TIME), 0, len(ref_time) - 1)
    shared = np.abs(ref_time[index] - time_) < SAME_TIME
    last = int(np.argmin(np.abs(time_ - stop)))
    if not shared.any() or abs(time_[last] - stop) >= SAME_TIME:
        raise ValueError(f"no row at {stop} s (the last at {time_[-1]!r} s)")
    found: dict[str, Any] = {"rows": len(time_), "shared": int(shared.sum()),
                             "max": {}, "max_at": {}, "at_stop": {}}
    for name in names:
        diff = np.abs(np.asarray(result[name]) - np.asarray(reference[name])[index])
        worst = int(np.argmax(np.where(shared, diff, -1.0)))
        found["max"][name] = float(diff[worst])
        found["max_at"][name] = round(float(time_[worst]), 6)
        found["at_stop"][name] = float(diff[last])
    return found


@dataclass
class Targets:
    """The archive, the exported FMU (None: not exported) and the reference run of
    ``orchestrate`` on the archive (its columns, its wall time [s])."""

    ssp: Path
    fmu: Path | None
    reference: dict[str, list[float]]
    wall: float


def prepare(folder: Path, stop: float = STOP, ssp: Path | None = None,
            export: bool = True) -> Targets:
    """Build the archive from the sources into ``folder`` (or take ``ssp``), export it
    into ``folder`` (``export``) and run ``orchestrate`` on it for ``stop`` seconds."""
    from orchestrator import simulate

    if ssp is None:
        from arm2.build import build_ssp

        ssp = build_ssp(folder / "arm2.ssp")
    fmu = export_single_fmu(ssp, folder / "arm2.fmu") if export else None
    start = time.perf_counter()
    result = simulate(ssp, stop_time=stop, variables=list(VALUES))
    wall = time.perf_counter() - start
    if result.status != "completed":
        raise RuntimeError(f"orchestrate: {result.status}")
    reference = {"time": list(result.time), **{n: list(result[n]) for n in VALUES}}
    return Targets(ssp, fmu, reference, wall)


def export_single_fmu(ssp: Path, fmu: Path) -> Path:
    """``orchestrate export SSP -o FMU``; the FMU's path."""
    from orchestrator.export import export_fmu

    return export_fmu(ssp, fmu).path


def run_host(host: Host, targets: Targets, folder: Path, cache: Path | None = None,
             stop: float = STOP, h: float = H, timeout: float = 1800) -> dict[str, Any]:
    """Run ``host`` in its environment; its JSON line as a dict (``status`` "ok",
    "failed" with ``error`` the host's last line, or "unavailable")."""
    line: dict[str, Any] = {"host": host.name, "target": host.target, "needs": host.needs}
    env = ENVIRONMENTS[host.env]
    line["packages"] = list(env.requirements)
    try:
        python = env_python(env, cache)
    except HostUnavailable as error:
        return {**line, "status": "unavailable", "error": str(error)}
    work = folder / host.name
    work.mkdir(parents=True, exist_ok=True)
    script = work / "host.py"
    script.write_text(host.program)
    out = work / "result.csv"
    out.unlink(missing_ok=True)
    target = targets.ssp if host.target == "ssp" else targets.fmu
    if target is None:
        raise ValueError(f"{host.name} runs the exported FMU: prepare(..., export=True)")
    environ = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    if host.env == "repository":
        environ["PYTHONPATH"] = str(REPO)
    start = time.perf_counter()
    done = subprocess.run([str(python), str(script), str(target), repr(h), repr(stop),
                           str(out), *host.args, *VALUES],
                          cwd=work, env=environ, capture_output=True, text=True,
                          timeout=timeout)
    line["wall_s"] = round(time.perf_counter() - start, 2)
    notes = out.with_name(out.name + ".json")
    if notes.exists():
        line["notes"] = json.loads(notes.read_text())
    lines = (done.stderr or done.stdout).strip().splitlines()
    failure = lines[-1] if lines else f"exit {done.returncode}, no output"
    if not out.exists():
        return {**line, "status": "failed", "exit": done.returncode, "error": failure}
    result = read_columns(out)
    try:
        found = deviations(result, targets.reference, stop)
    except ValueError as error:  # it stopped early: its own failure if it said one
        return {**line, "status": "failed", "exit": done.returncode,
                "error": failure if done.returncode else str(error)}
    if done.returncode != 0:
        # a result up to the stop time, then an abnormal end: with pythonfmu FMUs in
        # the process typically pythonfmu 0.7.0's abort at exit (glibc's "corrupted
        # double-linked list", docs/testing.md), which orchestrate works around
        line.update({"exit": done.returncode, "exit_error": failure})
    last = min(range(len(result["time"])), key=lambda k: abs(result["time"][k] - stop))
    return {**line, "status": "ok", **found,
            "at_stop_values": {n: result[n][last] for n in VALUES if n in result}}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--hosts", default=",".join(HOSTS),
                        help=f"comma-separated, of {', '.join(HOSTS)} (default: all)")
    parser.add_argument("--venvs", type=Path, default=None,
                        help=f"folder of the hosts' virtual environments (default "
                             f"${CACHE_ENV}, else build/hosts)")
    parser.add_argument("--stop-time", type=float, default=STOP)
    args = parser.parse_args(argv)
    chosen = [name.strip() for name in args.hosts.split(",") if name.strip()]
    unknown = [name for name in chosen if name not in HOSTS]
    if unknown:
        parser.error(f"unknown host {unknown[0]!r} (hosts: {', '.join(HOSTS)})")
    with tempfile.TemporaryDirectory(prefix="arm2_hosts_") as tmp:
        targets = prepare(Path(tmp), args.stop_time)
        last = len(targets.reference["time"]) - 1
        print(json.dumps({"host": "orchestrate", "target": "ssp", "status": "ok",
                          "wall_s": round(targets.wall, 2),
                          "python": sysconfig.get_python_version(),
                          "at_stop_values": {n: targets.reference[n][last] for n in VALUES}}),
              flush=True)
        for name in chosen:
            print(json.dumps(run_host(HOSTS[name], targets, Path(tmp), args.venvs,
                                      args.stop_time)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
