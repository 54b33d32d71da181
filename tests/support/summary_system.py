"""A small system around the CoSummary test FMU (tests/support/fmus/CoSummary.py) for the
verdict, provenance and validate tests."""

from __future__ import annotations

import shutil
from pathlib import Path

from fmus.build import FmuSource, build_fmu
from tests.support.ssp_helpers import (
    TEST_FMUS,
    build_test_fmus,
    component,
    connection,
    inline_parameters,
    write_ssd,
)

SUMMARY_FMU = "CoSummary"


def build_fmus(dest: Path) -> dict[str, Path]:
    """CoRamp, CoGain, CoIntegrator and CoSummary built into ``dest``."""
    fmus = build_test_fmus(dest)
    fmus[SUMMARY_FMU] = build_fmu(FmuSource(SUMMARY_FMU, TEST_FMUS, ()), dest)
    return fmus


def system_folder(tmp_path: Path, fmus: dict[str, Path]) -> Path:
    """An empty SSP folder whose resources/ holds every test FMU."""
    folder = tmp_path / "sys"
    (folder / "resources").mkdir(parents=True)
    for path in fmus.values():
        shutil.copy(path, folder / "resources" / path.name)
    return folder


def gain_chain(tmp_path: Path, step_size: float, k: float = 2.0,
               stop_time: float = 0.2) -> Path:
    """``ramp -> gain (k) -> integrator`` (CoRamp, CoGain, CoIntegrator) in a folder under
    ``tmp_path``; the sweep tests' system, whose integrator holds
    ``x_n = k h^2 n (n + 1) / 2`` after n steps of h."""
    folder = system_folder(tmp_path, build_test_fmus(tmp_path / "fmus"))
    write_ssd(folder, [component("ramp", "CoRamp"),
                       component("gain", "CoGain", bindings=inline_parameters({"k": k})),
                       component("integrator", "CoIntegrator")],
              [connection("ramp.y", "gain.u"), connection("gain.y", "integrator.u")],
              stop_time=stop_time, step_size=step_size)
    return folder


def probe(name: str = "probe", **parameters: float | bool) -> str:
    """A CoSummary component with inline parameters (Real, or Boolean for bools)."""
    rows = []
    for key, value in parameters.items():
        if isinstance(value, bool):
            rows.append(f'<ssv:Parameter name="{key}"><ssv:Boolean value="'
                        f'{str(value).lower()}"/></ssv:Parameter>')
        else:
            rows.append(f'<ssv:Parameter name="{key}"><ssv:Real value="{value!r}"/>'
                        "</ssv:Parameter>")
    bindings = ("<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
                f'<ssv:ParameterSet version="1.0" name="inline"><ssv:Parameters>'
                f"{''.join(rows)}</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>"
                "</ssd:ParameterBinding></ssd:ParameterBindings>") if rows else ""
    return component(name, SUMMARY_FMU, bindings=bindings)


def write_probe_system(folder: Path, *elements: str, stop_time: float = 1.0) -> Path:
    """SystemStructure.ssd with the given components and no connections."""
    return write_ssd(folder, list(elements) or [probe()], [], stop_time=stop_time)
