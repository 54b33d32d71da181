"""A metric computes with numbers: one that reads a text (FMI String) output is refused
before the sweep starts, in one line, instead of failing every case."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

import orchestrator
from fmus.build import FmuSource, build_fmu
from orchestrator.errors import UsageError
from orchestrator.study.metrics import check_metrics, parse_metric
from tests.support.ssp_helpers import component, write_ssd

TEST_FMUS = Path(__file__).resolve().parents[2] / "support" / "fmus"

pytestmark = pytest.mark.integration


def test_the_pre_check_refuses_a_text_column() -> None:
    columns = {"a.label": None, "a.count": None}
    metric = parse_metric("last=final(a.label)")
    check_metrics([metric], columns)  # without the column types: not known to be text
    with pytest.raises(UsageError) as caught:
        check_metrics([metric], columns, text_columns={"a.label"})
    assert str(caught.value) == ("--metric: metric 'last': column 'a.label' holds text (an "
                                 "FMI String output); a metric computes with numbers")
    check_metrics([parse_metric("n=max(a.count)")], columns, text_columns={"a.label"})


@pytest.fixture(scope="module")
def types_system(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("types_system")
    fmu = build_fmu(FmuSource("CoTypes", TEST_FMUS, ()), folder / "build")
    (folder / "resources").mkdir()
    shutil.copy(fmu, folder / "resources" / "CoTypes.fmu")
    return write_ssd(folder, [component("a", "CoTypes")], [], stop_time=0.3, step_size=0.1)


def test_a_sweep_with_a_metric_over_text_is_refused_before_any_case(
        types_system: Path, tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    message = ("--metric: metric 'last': column 'a.label' holds text (an FMI String "
               "output); a metric computes with numbers")
    with pytest.raises(UsageError, match=f"^{re.escape(message)}$"):
        orchestrator.sweep(types_system.parent, grid={"a.p_Real": [1, 2]},
                           metrics=["last=final(a.label)"], output_dir=out, workers=1)
    assert not out.exists()  # refused before the folder, the cluster or a case
