"""The SSP loader survives malformed input: every failure is an InputError, never a crash."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from orchestrator.errors import InputError
from orchestrator.run import check
from tests.ssp_helpers import (
    build_test_fmus,
    component,
    connection,
    inline_parameters,
    write_ssd,
    write_ssv,
)

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def valid_system(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("robust")
    resources = folder / "resources"
    resources.mkdir()
    for path in build_test_fmus(tmp_path_factory.mktemp("fmus")).values():
        shutil.copy(path, resources / path.name)
    write_ssv(folder / "set.ssv", {"gain.k": 2.0, "integrator.x0": 1.0})
    bindings = ('<ssd:ParameterBindings><ssd:ParameterBinding source="set.ssv"/>'
                "</ssd:ParameterBindings>")
    units = ('<ssd:Units><ssc:Unit name="ms"><ssc:BaseUnit s="1" factor="0.001"/>'
             "</ssc:Unit></ssd:Units>")
    write_ssd(folder, [component("ramp", "CoRamp",
                                 connectors='<ssd:Connector name="y" kind="output">'
                                            '<ssc:Real unit="ms"/></ssd:Connector>'),
                       component("gain", "CoGain", bindings=inline_parameters({"k": 3.0})),
                       component("integrator", "CoIntegrator")],
              [connection("ramp.y", "gain.u", '<ssc:LinearTransformation factor="2"/>'),
               connection("gain.y", "integrator.u")],
              system_bindings=bindings, units=units, step_size=0.01)
    check(folder)  # the unmutated system is valid
    return folder


mutation = st.tuples(st.sampled_from(["delete", "duplicate", "insert", "replace"]),
                     st.floats(0, 1), st.floats(0, 1),
                     st.text(alphabet='<>/="ab.1 -\x00é', max_size=12))


def _mutate(text: str, ops: list[tuple[str, float, float, str]]) -> str:
    for kind, a, b, junk in ops:
        i, j = sorted((int(a * len(text)), int(b * len(text))))
        j = min(j, i + 80)
        if kind == "delete":
            text = text[:i] + text[j:]
        elif kind == "duplicate":
            text = text[:j] + text[i:j] + text[j:]
        elif kind == "insert":
            text = text[:i] + junk + text[i:]
        else:
            text = text[:i] + junk + text[j:]
    return text


@settings(max_examples=120, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(target=st.sampled_from(["SystemStructure.ssd", "set.ssv"]),
       ops=st.lists(mutation, min_size=1, max_size=3))
def test_mutated_files_raise_input_errors_only(valid_system: Path, tmp_path_factory,
                                               target: str, ops) -> None:
    folder = tmp_path_factory.mktemp("m")
    shutil.copytree(valid_system, folder, dirs_exist_ok=True)
    path = folder / target
    path.write_bytes(_mutate(path.read_text(), ops).encode("utf-8", "surrogatepass"))
    try:
        check(folder)
    except InputError as err:
        message = str(err)
        assert message and "\n" not in message.split(" (and ")[0]


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.floats(0.05, 0.95))
def test_truncated_archive_is_an_input_error(valid_system: Path, tmp_path_factory,
                                             cut: float) -> None:
    folder = tmp_path_factory.mktemp("z")
    archive = folder / "sys.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        for path in valid_system.rglob("*"):
            if path.is_file():
                zf.write(path, path.relative_to(valid_system).as_posix())
    data = archive.read_bytes()
    archive.write_bytes(data[: int(len(data) * cut)])
    with pytest.raises(InputError):
        check(archive)


def test_archive_entry_escaping_the_folder_is_refused(tmp_path: Path) -> None:
    archive = tmp_path / "evil.ssp"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("../outside.txt", "x")
        zf.writestr("SystemStructure.ssd", "<x/>")
    with pytest.raises(InputError, match="escapes the archive"):
        check(archive)
    assert not (tmp_path.parent / "outside.txt").exists()
