"""The FMUs outside our orchestrator: fmpy's own simulate_fmu, fmpy's command line,
and a minimal C host that is not Python at all (see docs/third-party-tools.md).

The fmpy chain planner → body → drives → body is coupled through recorded signals,
the way a user wires the FMUs by hand. fmpy's ``simulate_fmu`` sets the inputs of t,
steps to t + h and records the outputs at t + h *before* it sets the inputs of t + h:
an output with direct feedthrough recorded in row k belongs to the inputs of row
k − 1 (row 0 is sampled after initialization with the inputs of t = 0). Outputs that
depend on states only (the drives' q, qd, the planner's outputs) need no shift.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
import sysconfig
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.util import read_csv

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[2]
PARAMETERS = REPO / "ssp" / "arm2" / "parameters"
SSV_NS = "{http://ssp-standard.org/SSP1/SystemStructureParameterValues}"
JOINTS = ("rotation", "stretch", "lateral", "vertical")
STOP, H = 20.0, 1e-3


def _ssv(path: Path) -> dict[str, float | int | str]:
    values: dict[str, float | int | str] = {}
    for par in ET.parse(path).getroot().iter(f"{SSV_NS}Parameter"):
        (typed,) = list(par)
        kind, text = typed.tag.removeprefix(SSV_NS), typed.get("value")
        values[par.get("name")] = (float(text) if kind == "Real" else
                                   int(text) if kind == "Integer" else text)
    return values


def _instance(values: dict, prefix: str) -> dict:
    """Start values of one SSP instance: 'rotation.P' -> 'P'."""
    return {k[len(prefix) + 1:]: v for k, v in values.items() if k.startswith(prefix + ".")}


def _structured(time: np.ndarray, columns: dict[str, np.ndarray]) -> np.ndarray:
    data = np.zeros(len(time), dtype=[("time", np.float64)]
                    + [(name, np.float64) for name in columns])
    data["time"] = time
    for name, values in columns.items():
        data[name] = values
    return data


def _row_for_inputs_of_t(column: np.ndarray) -> np.ndarray:
    """Direct-feedthrough output aligned with the input times (see module docstring)."""
    return np.append(column[1:], column[-1])


@pytest.fixture(scope="module")
def physical() -> dict:
    """The physical set as 'instance.variable' -> value (one .ssv per component)."""
    values = {}
    for path in sorted((PARAMETERS / "physical").glob("*.ssv")):
        values.update({f"{path.stem}.{k}": v for k, v in _ssv(path).items()})
    return values


@pytest.fixture(scope="module")
def chain(fmu_dir: Path, physical: dict) -> dict[str, np.ndarray]:
    """planner → body (gravity loads) → four drives → body, each by fmpy.simulate_fmu."""
    table1 = _ssv(PARAMETERS / "table1.ssv")
    planner = simulate_fmu(str(fmu_dir / "QuinticPlanner.fmu"), stop_time=STOP,
                           output_interval=H, start_values=table1)
    t = planner["time"]
    # The body's jerk inputs are left at 0: its direct outputs then follow its inputs
    # (with jerks it continues the motion to the step's end for a host that reads
    # right after the step, and the row shift below would no longer hold).
    body_inputs = [f"{j}.{v}" for j in JOINTS for v in ("q", "qd", "qdd")]
    body_start = _instance(physical, "body")
    body_plan = simulate_fmu(str(fmu_dir / "BodyTilt.fmu"), stop_time=STOP, output_interval=H,
                             start_values=body_start,
                             input=_structured(t, {n: planner[n] for n in body_inputs}))
    drives = {}
    for j in JOINTS:
        # the whole arm's loads on every drive (with their rates), and the rotation's load
        # inertia: all direct feedthrough of the body's inputs, so shifted by a row
        loads = {name: _row_for_inputs_of_t(body_plan[f"{name}.{j}"])
                 for name in ("tau_load", "tau_load_rate", "tau_load_acc")}
        if j == "rotation":
            loads.update({name: _row_for_inputs_of_t(body_plan[f"{name}.rotation"])
                          for name in ("J_load", "J_load_rate")})
        tau = loads["tau_load"]
        inputs = _structured(t, {"U": np.zeros_like(t), "q_ref": planner[f"{j}.q"],
                                 "qd_ref": planner[f"{j}.qd"], "qdd_ref": planner[f"{j}.qdd"],
                                 "qddd_ref": planner[f"{j}.qddd"], **loads})
        variant = "JointMotorRevolute" if j == "rotation" else "JointMotorPrismatic"
        drives[j] = simulate_fmu(str(fmu_dir / f"{variant}.fmu"), stop_time=STOP,
                                 output_interval=H, start_values=_instance(physical, j),
                                 input=inputs, output=["q", "qd", "qdd", "force", "U_applied"])
        drives[j + ".tau_load"] = tau
    body_drives = simulate_fmu(
        str(fmu_dir / "BodyTilt.fmu"), stop_time=STOP, output_interval=H,
        start_values=body_start,
        input=_structured(t, {name: drives[name.split(".")[0]][name.split(".")[1]]
                              for name in body_inputs}))
    return {"planner": planner, "body_plan": body_plan, "body_drives": body_drives, **drives}


def test_planner_alone_reaches_table1(chain):
    planner = chain["planner"]
    table1 = _ssv(PARAMETERS / "table1.ssv")
    times = [float(x) for x in table1["via_times"].split()]
    for j in JOINTS:
        via = [float(x) for x in table1[f"{j}.via"].split()]
        for tv, qv in zip(times, via):
            k = int(np.argmin(np.abs(planner["time"] - tv)))
            assert planner[f"{j}.q"][k] == qv  # measured: exact at the via points


def test_body_gravity_load_matches_readme_formula_after_row_shift(chain, physical):
    """Checks the alignment of direct-feedthrough outputs that the chain relies on."""
    p = _instance(physical, "body")
    planner, body = chain["planner"], chain["body_plan"]
    theta, d3 = planner["rotation.q"], planner["stretch.q"]
    expected = p["g"] * np.cos(theta) * (p["m_arm"] * (d3 - p["l_arm"] / 2) + p["m_hand"] * d3)
    aligned = _row_for_inputs_of_t(body["load.rotation"])
    assert np.array_equal(aligned, expected)  # measured: bit-identical
    # without the shift the comparison is off by the one-step change of the load
    assert np.max(np.abs(body["load.rotation"] - expected)) > 1e-4


#: max |drive q - planner q| over 0-20 s [rad or m]: 10x the measured tracking error.
FMPY_TRACKING = {"rotation": 7.4e-5,   # measured 7.37e-6
                 "stretch": 1.0e-6,    # measured 1.04e-7
                 "lateral": 5.1e-7,    # measured 5.10e-8
                 "vertical": 2.7e-7}   # measured 2.65e-8
#: max |drive q - monolithic reference| over 0-15 s [rad or m], 10x measured: every
#: joint carries the whole arm's loads and sees the coupling error of the hand-wired
#: chain (the body's loads from the plan's motion, not the drives').
FMPY_VS_REFERENCE = {"rotation": 5.5e-7,   # measured 5.51e-8
                     "stretch": 8.5e-10,   # measured 8.54e-11
                     "lateral": 5.0e-8,    # measured 4.96e-9
                     "vertical": 8.4e-12}  # measured 8.41e-13
#: |drive force - the load it is given| at 20 s [N.m or N], 10x measured: the body's
#: roll still rings down there and the loads follow it, so the drive holds a slowly
#: varying load, within the lag of its current.
FMPY_HOLDING = {"rotation": 3.2e-6,   # measured 3.16e-7
                "stretch": 1.6e-6,    # measured 1.58e-7
                "lateral": 1.1e-5,    # measured 1.07e-6
                "vertical": 2.7e-10}  # measured 2.68e-11


@pytest.fixture(scope="module")
def reference() -> np.ndarray:
    """The monolithic reference (ssp/reference/arm2_ref.csv, 0-15 s on a 0.01-s grid)."""
    return read_csv(str(REPO / "ssp" / "reference" / "arm2_ref.csv"))


def _at_reference_times(data: np.ndarray, reference: np.ndarray) -> np.ndarray:
    idx = np.searchsorted(data["time"], reference["time"] - 1e-12)
    # measured 1.8e-15 (fmpy's k * h vs the CSV's decimal times); 10x
    assert np.max(np.abs(data["time"][idx] - reference["time"])) <= 1.8e-14
    return data[idx]


@pytest.mark.parametrize("joint", JOINTS)
def test_drive_follows_the_planner_through_fmpy(chain, reference, joint):
    """Servo mode with the physical parameter set; every drive carries the whole arm's
    load from the body (and the rotation the arm's inertia, ``J_load``)."""
    planner, drive = chain["planner"], chain[joint]
    err = np.max(np.abs(drive["q"] - planner[f"{joint}.q"]))
    assert err <= FMPY_TRACKING[joint]
    rows = _at_reference_times(drive, reference)
    assert np.max(np.abs(rows["q"] - reference[f"{joint}.q"])) <= FMPY_VS_REFERENCE[joint]
    assert np.max(np.abs(drive["U_applied"])) <= 24.0
    # after the motion the drive holds the load it is given
    k = -1
    tau = chain[f"{joint}.tau_load"][k]
    k_joint = 1.0 if joint == "rotation" else 0.0025
    assert drive["force"][k] == pytest.approx(tau / k_joint, abs=FMPY_HOLDING[joint])


def test_body_driven_by_the_drives(chain, physical, reference):
    p = _instance(physical, "body")
    by_plan, by_drives = chain["body_plan"], chain["body_drives"]
    assert by_drives["tilt"][0] == p["slope_deg"]
    # the drives follow the plan closely, so the body barely notices the difference
    # (measured 3.98e-8 deg along the line, 2.21e-5 deg across it; 10x) ...
    assert np.max(np.abs(by_drives["tilt"] - by_plan["tilt"])) < 4.0e-7
    assert np.max(np.abs(by_drives["tilt_cross"] - by_plan["tilt_cross"])) < 2.2e-4
    # ... and the chain is the monolithic model (tilt is a state: no row shift);
    # measured 2.84e-7 deg along the line, 7.02e-5 deg across it (the coupling error of
    # the hand-wired chain); 10x
    rows = _at_reference_times(by_drives, reference)
    assert np.max(np.abs(rows["tilt"] - reference["body.tilt"])) <= 2.8e-6
    assert np.max(np.abs(rows["tilt_cross"] - reference["body.tilt_cross"])) <= 7.0e-4
    # kinematics of the drive outputs, with the row shift of direct feedthrough
    theta, d3 = chain["rotation"]["q"], chain["stretch"]["q"]
    d1, d4 = chain["lateral"]["q"], chain["vertical"]["q"]
    for name, expected in (("end.x", d3 * np.sin(theta)), ("end.y", d4),
                           ("end.z", d1 + d3 * np.cos(theta))):
        # measured: bit-identical (but the last row, which has no next one to shift:
        # the drives still move by round-off at 20 s under the ringing body's loads)
        assert np.array_equal(_row_for_inputs_of_t(by_drives[name])[:-1], expected[:-1]), name
    # at rest (20 s) the cross-line reading is the static roll of the pose (readme: only
    # the gravity moment -m g z is left, z = z_base + d1 + r cos θ2; d4 does not enter)
    def gravity_moment(k: int) -> float:
        z_arm = p["z_base"] + d1[k] + (d3[k] - p["l_arm"] / 2) * math.cos(theta[k])
        z_hand = p["z_base"] + d1[k] + d3[k] * math.cos(theta[k])
        return -p["g"] * (p["m_arm"] * z_arm + p["m_hand"] * z_hand)

    # The roll stiffness there: the body's own (a pendulum of m_body at l_body) and the
    # weight of arm and hand at their depth below the line, g Σ m (h_base − r sin θ2).
    k_arm = p["g"] * sum(mass * (p["h_base"] - r * math.sin(theta[-1])) for mass, r in (
        (p["m_arm"], d3[-1] - p["l_arm"] / 2), (p["m_hand"], d3[-1])))
    stiffness = p["m_body"] * p["g"] * p["l_body"] + p["k_clamp"] + k_arm
    shift = (gravity_moment(-1) - gravity_moment(0)) / stiffness
    # lateral travel 0.178 m; measured 3.8e-4 (the rounding of the quoted -2.115 deg)
    assert math.degrees(shift) == pytest.approx(-2.115, abs=1e-3)
    # measured 1.2e-4 deg (ring-down left at 20 s: the body's roll decays as
    # e^(-c t / 2 (I + J)), about e^(-0.37 t)); 10x
    assert by_drives["tilt_cross"][-1] == pytest.approx(math.degrees(shift), abs=1.2e-3)


# -- fmpy's command line ----------------------------------------------------------------------

def _eq19_rotation(t: float) -> tuple[float, float]:
    """Closed form of eq. (15) (rotation, 24 V, from rest; the paper's K_a = 0.5): ω(t),
    i(t)."""
    a = np.array([[0.0, 0.91], [-5.0, -10.0]])
    b = np.array([0.0, 240.0])
    x_ss = -np.linalg.solve(a, b)
    lam, v = np.linalg.eig(a)
    x = x_ss + (v @ (np.linalg.solve(v, -x_ss) * np.exp(lam * t))).real
    return float(x[0]), float(x[1])


def test_fmpy_command_line_runs_the_open_loop_motor(fmu_dir, tmp_path):
    out = tmp_path / "open_loop.csv"
    fmpy_cli = Path(sys.executable).with_name("fmpy")
    command = [str(fmpy_cli), "simulate", str(fmu_dir / "JointMotorRevolute.fmu"),
               "--start-values", "mode", "0", "U", "24", "P", str(1 / 0.91), "K_a", "0.5",
               "--stop-time", "3", "--output-interval", "0.01",
               "--output-variables", "omega", "i", "--output-file", str(out)]
    subprocess.run(command, check=True, capture_output=True, timeout=120)
    data = np.genfromtxt(out, delimiter=",", names=True)
    omega, current = _eq19_rotation(3.0)
    assert data["time"][-1] == 3.0
    assert data["omega"][-1] == pytest.approx(omega, rel=2.2e-13)  # measured 2.2e-14
    assert data["i"][-1] == pytest.approx(current, rel=5.9e-13)  # measured 5.95e-14


# -- a host that is not Python -------------------------------------------------------------------

HOST_C = r"""
/* Minimal FMI 2.0 co-simulation host: dlopen the FMU binary, set values, step, read.
   usage: host BINARY RESOURCE_URI GUID STOP STEP ITEM...
   ITEM: rVR=VALUE sets a Real, iVR=VALUE an Integer (before initialization),
         gVR prints a Real at the stop time. Logging is on unless HOST_LOGGING_OFF is set. */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef int fmi2Status;  /* 0 OK, 1 Warning, 2 Discard, 3 Error, 4 Fatal */
typedef struct {
  void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
  void *(*allocateMemory)(size_t, size_t);
  void (*freeMemory)(void *);
  void (*stepFinished)(void *, fmi2Status);
  void *componentEnvironment;
} fmi2CallbackFunctions;

static void logger(void *env, const char *name, fmi2Status status, const char *category,
                   const char *message, ...) {
  va_list args;
  (void)env;
  va_start(args, message);
  fprintf(stderr, "log [%s|%d|%s] ", name, status, category ? category : "");
  vfprintf(stderr, message, args);
  fprintf(stderr, "\n");
  va_end(args);
}

typedef fmi2Component (*Inst)(const char *, int, const char *, const char *,
                              const fmi2CallbackFunctions *, int, int);
typedef fmi2Status (*Setup)(fmi2Component, int, double, double, int, double);
typedef fmi2Status (*Call)(fmi2Component);
typedef void (*Free)(fmi2Component);
typedef fmi2Status (*Reals)(fmi2Component, const fmi2ValueReference *, size_t, double *);
typedef fmi2Status (*Ints)(fmi2Component, const fmi2ValueReference *, size_t, int *);
typedef fmi2Status (*Step)(fmi2Component, double, double, int);

#define LOAD(type, name) type name = (type)dlsym(lib, #name); \
  if (!name) { fprintf(stderr, "missing %s\n", #name); return 2; }

int main(int argc, char **argv) {
  if (argc < 6) { fprintf(stderr, "usage\n"); return 2; }
  void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
  if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
  LOAD(Inst, fmi2Instantiate) LOAD(Setup, fmi2SetupExperiment)
  LOAD(Call, fmi2EnterInitializationMode) LOAD(Call, fmi2ExitInitializationMode)
  LOAD(Step, fmi2DoStep) LOAD(Reals, fmi2GetReal) LOAD(Reals, fmi2SetReal)
  LOAD(Ints, fmi2SetInteger) LOAD(Call, fmi2Terminate) LOAD(Free, fmi2FreeInstance)
  fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
  fmi2Component c = fmi2Instantiate("host", 1 /* co-simulation */, argv[3], argv[2], &cb,
                                    0, getenv("HOST_LOGGING_OFF") ? 0 : 1);
  if (!c) { fprintf(stderr, "instantiate failed\n"); return 1; }
  double stop = atof(argv[4]), h = atof(argv[5]), out[16];
  fmi2ValueReference vr[16];
  int n = 0;
  if (fmi2SetupExperiment(c, 0, 0.0, 0.0, 1, stop) > 1) return 1;
  for (int k = 6; k < argc; k++) {
    fmi2ValueReference ref = (fmi2ValueReference)atoi(argv[k] + 1);
    const char *eq = strchr(argv[k], '=');
    if (argv[k][0] == 'r' && eq) {
      double v = atof(eq + 1);
      if (fmi2SetReal(c, &ref, 1, &v) > 1) return 1;
    } else if (argv[k][0] == 'i' && eq) {
      int v = atoi(eq + 1);
      if (fmi2SetInteger(c, &ref, 1, &v) > 1) return 1;
    } else if (argv[k][0] == 'g' && n < 16) {
      vr[n++] = ref;
    } else { fprintf(stderr, "bad item %s\n", argv[k]); return 2; }
  }
  fmi2Status st = fmi2EnterInitializationMode(c);
  if (st <= 1) st = fmi2ExitInitializationMode(c);
  if (st > 1) { fprintf(stderr, "initialization status %d\n", st); return 1; }
  long steps = (long)(stop / h + 0.5);
  for (long s = 0; s < steps; s++)
    if (fmi2DoStep(c, s * h, h, 1) > 1) { fprintf(stderr, "doStep failed\n"); return 1; }
  if (fmi2GetReal(c, vr, (size_t)n, out) > 1) return 1;
  printf("%.17g", steps * h);
  for (int k = 0; k < n; k++) printf(",%.17g", out[k]);
  printf("\n");
  fmi2Terminate(c);
  fmi2FreeInstance(c);
  return 0;
}
"""


def _libpython() -> Path | None:
    """The shared libpython of this interpreter (what LD_PRELOAD needs), if it has one."""
    libdir = Path(sysconfig.get_config_var("LIBDIR") or "")
    for name in (sysconfig.get_config_var("LDLIBRARY"), sysconfig.get_config_var("INSTSONAME")):
        if name and ".so" in name and (libdir / name).is_file():
            return libdir / name
    return None


@pytest.fixture(scope="module")
def c_host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None or sys.platform != "linux":
        pytest.skip("needs a C compiler on Linux")
    folder = tmp_path_factory.mktemp("c_host")
    (folder / "host.c").write_text(HOST_C)
    subprocess.run([compiler, "-O1", "-Wall", "-o", str(folder / "host"),
                    str(folder / "host.c"), "-ldl"], check=True, capture_output=True)
    return folder / "host"


def _unpacked(fmu: Path, dest: Path) -> tuple[Path, str, str, dict[str, int]]:
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(dest)
    md = read_model_description(str(fmu))
    binary = dest / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    refs = {v.name: v.valueReference for v in md.modelVariables}
    return binary, (dest / "resources").as_uri(), md.guid, refs


def _run_host(host: Path, libpython: Path | None, args: list[str], logging: bool = True
              ) -> subprocess.CompletedProcess:
    env = {} if libpython is None else {"LD_PRELOAD": str(libpython)}  # nothing else
    if not logging:
        env["HOST_LOGGING_OFF"] = "1"
    return subprocess.run([str(host), *args], env=env, capture_output=True, text=True,
                          timeout=120)


def test_c_host_needs_libpython_and_nothing_else(c_host, fmu_dir, tmp_path):
    libpython = _libpython()
    if libpython is None:
        pytest.skip("this interpreter has no shared libpython")
    binary, uri, guid, ref = _unpacked(fmu_dir / "JointMotorRevolute.fmu", tmp_path / "jm")
    args = [str(binary), uri, guid, "3", "0.01", f"i{ref['mode']}=0", f"r{ref['U']}=24",
            f"r{ref['P']}={1 / 0.91!r}", f"r{ref['K_a']}=0.5", f"g{ref['omega']}",
            f"g{ref['i']}"]
    missing = _run_host(c_host, None, args)
    assert missing.returncode == 3 and "undefined symbol" in missing.stderr
    done = _run_host(c_host, libpython, args)
    assert done.returncode == 0, done.stderr
    t, omega, current = (float(x) for x in done.stdout.split(","))
    expected = _eq19_rotation(3.0)
    assert t == 3.0
    assert omega == pytest.approx(expected[0], rel=2.2e-13)  # measured 2.2e-14
    assert current == pytest.approx(expected[1], rel=5.9e-13)  # measured 5.95e-14


def test_c_host_errors_are_fatal_and_logged_only_with_logging_on(c_host, fmu_dir, tmp_path):
    libpython = _libpython()
    if libpython is None:
        pytest.skip("this interpreter has no shared libpython")
    binary, uri, guid, ref = _unpacked(fmu_dir / "JointMotorRevolute.fmu", tmp_path / "jm")
    args = [str(binary), uri, guid, "1", "0.01", f"r{ref['P']}=0", f"g{ref['omega']}"]
    logged = _run_host(c_host, libpython, args)
    assert logged.returncode == 1
    assert "initialization status 4" in logged.stderr  # fmi2Fatal
    assert "invalid parameter: P" in logged.stderr
    silent = _run_host(c_host, libpython, args, logging=False)
    assert silent.returncode == 1
    assert "initialization status 4" in silent.stderr
    assert "log [" not in silent.stderr


@pytest.mark.parametrize("fmu, outputs, expected", [
    ("QuinticPlanner.fmu", ("rotation.q", "stretch.q"), (0.0, (0.3155 + 0.4655) / 2)),
    ("BodyTilt.fmu", ("tilt", "end.x"), (10.0, -0.3155)),
])
def test_c_host_runs_the_other_fmus(c_host, fmu_dir, tmp_path, fmu, outputs, expected):
    libpython = _libpython()
    if libpython is None:
        pytest.skip("this interpreter has no shared libpython")
    binary, uri, guid, ref = _unpacked(fmu_dir / fmu, tmp_path / "x")
    done = _run_host(c_host, libpython, [str(binary), uri, guid, "2.5", "0.001",
                                         *[f"g{ref[name]}" for name in outputs]])
    assert done.returncode == 0, done.stderr
    values = [float(x) for x in done.stdout.split(",")[1:]]
    assert values == list(expected)  # measured: exact (printed with 17 digits)

