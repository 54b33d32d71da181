"""What every sweep table holds without being asked: a column per run-summary value the
FMUs declare, and the default metric set of the product whose archive is swept.

The system is the CoSummary probe (tests/support/fmus/CoSummary.py), whose declared values have
closed forms at the end of its 1-s run with slope s and limit L: ``max(ramp) = s`` [m],
``min(dip) = -s`` [m], ``any(over)`` = (s > L), ``elapsed`` = 1 s (final) and
``max(hidden) = 10 s`` [m] (a local). A product registered for the test names a metric
file for that archive.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import orchestrator
from orchestrator import artifacts, cli
from orchestrator.artifacts import Product
from orchestrator.errors import UsageError
from orchestrator.plugins import product_default_metrics
from orchestrator.study import cli as sweep_cli
from orchestrator.study import worker as sweep_worker
from orchestrator.study.inputs import packed_system as _packed
from orchestrator.study.metrics import (
    MetricSet,
    choose_metric_set,
    fit_to_run,
    parse_metric,
    read_metric_file,
)
from orchestrator.study.sweep import read_sweep_table
from tests.support.summary_system import build_fmus, probe, system_folder, write_probe_system

REPO = Path(__file__).resolve().parents[3]
#: The probe's summary columns: name -> (type, unit), in the FMU's order.
PROBE_COLUMNS = {"max(probe.ramp)": ("Real", "m"), "min(probe.dip)": ("Real", "m"),
                 "any(probe.over)": ("Boolean", None), "probe.elapsed": ("Real", "s"),
                 "max(probe.hidden)": ("Real", "m")}
DEFAULT_METRICS = """# the probe's default set
peak = max(probe.ramp)
late = range(probe.ramp, window=0.5:2)   # beyond the 1-s run: left out
"""


@pytest.fixture(scope="module")
def probe_system(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The probe system as an archive ``probe.ssp`` (a product's archive is one)."""
    tmp = tmp_path_factory.mktemp("sweep_defaults")
    folder = system_folder(tmp, build_fmus(tmp / "fmus"))
    write_probe_system(folder, probe(slope=2.0))
    name, data = _packed(folder)
    archive = tmp / "probe.ssp"
    archive.write_bytes(data)
    (tmp / "probe.metrics").write_text(DEFAULT_METRICS)
    return archive


@pytest.fixture
def product(probe_system: Path, monkeypatch: pytest.MonkeyPatch) -> Product:
    """A product (not buildable: no sources) whose archive is the probe's."""
    found = Product(name="probe", archive=probe_system,
                    sources=probe_system.parent / "no-sources",
                    build_fmus=lambda dest: [], inputs=dict,
                    write_zip=lambda target, entries: target,
                    default_metrics=probe_system.parent / "probe.metrics")
    monkeypatch.setattr(artifacts, "registered_products", lambda: {"probe": found})
    return found


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    """One worker process, shared by the sweeps of this module."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as local:
        yield local.scheduler_address


# -- the columns of the declared summary values ----------------------------------------

def test_summary_columns_are_named_typed_and_united_by_the_declaration(
        probe_system: Path) -> None:
    from orchestrator.run import assemble_checked
    from orchestrator.settings import RunSettings
    from orchestrator.ssp.reader import open_ssp

    with open_ssp(probe_system) as desc:
        columns = sweep_worker.summary_columns(assemble_checked(desc, RunSettings()))
    assert {c.name: (c.kind, c.unit) for c in columns} == PROBE_COLUMNS
    assert list(PROBE_COLUMNS) == [c.name for c in columns]  # the run summary's order
    assert [c.label for c in columns][:2] == ["peak ramp", "lowest dip"]


def test_a_case_row_holds_every_declared_value(probe_system: Path) -> None:
    """run_case in this process: the row has the closed forms, and the case's own value
    (slope 3, limit 2.5: over from t = 5/6 s) reaches them."""
    import hashlib

    data = probe_system.read_bytes()
    digest = hashlib.sha256(data).hexdigest()
    spec = sweep_worker.SweepSpec(
        name="probe.ssp", digest=digest, parameter_sets=(), stop_time=None,
        step_size=None, algorithm=None, event_times=(), strict=False,
        variables=("probe.ramp",), metrics=(), keep=None, step_timeout=None,
        input_record={"input": {"sha256": digest}}, plugin="test",
        summary=tuple(PROBE_COLUMNS))
    try:
        over = sweep_worker.run_case(spec, "a", (("probe.slope", "3"), ("probe.limit", "2.5")),
                                     data=data)["row"]
        under = sweep_worker.run_case(spec, "b", (), data=data)["row"]
    finally:
        for kept in list(sweep_worker._KEPT.values()):
            kept.remove()
        sweep_worker._KEPT.clear()
    # measured: exact (the master's time at the end is 1.0, the products are exact)
    assert {name: over[name] for name in PROBE_COLUMNS} == {
        "max(probe.ramp)": 3.0, "min(probe.dip)": -3.0, "any(probe.over)": True,
        "probe.elapsed": 1.0, "max(probe.hidden)": 30.0}
    assert under["any(probe.over)"] is False and under["max(probe.ramp)"] == 2.0
    assert over["status"] == "completed"


def test_summary_values_of_a_run_record_are_the_row_values(tmp_path: Path) -> None:
    record = {"summary_values": [
        {"component": "gain", "variable": "y", "reduce": "final", "value": 2.5},
        {"component": "gain", "variable": "y", "reduce": "max", "value": 4.0},
        {"component": "gain", "variable": "flag", "reduce": "any", "value": None}]}
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "c.run.json").write_text(json.dumps(record))
    names = ["gain.y", "max(gain.y)", "any(gain.flag)", "min(gain.y)"]
    assert sweep_worker.recorded_summary(tmp_path, "runs/c.run.json", names) == {
        "gain.y": 2.5, "max(gain.y)": 4.0, "any(gain.flag)": None, "min(gain.y)": None}
    (tmp_path / "runs" / "bad.run.json").write_text("{not json")
    for record_path in ("runs/bad.run.json", "runs/none.run.json", "", None):
        assert sweep_worker.recorded_summary(tmp_path, record_path, ["gain.y"]) == {
            "gain.y": None}


def test_summary_columns_keep_their_type_where_values_are_missing() -> None:
    values = pd.Series([1.5, None, math.nan], dtype=object)
    real = sweep_worker.typed_summary(values, "Real")
    assert real.dtype == float and real[0] == 1.5 and real[1:].isna().all()
    whole = sweep_worker.typed_summary(pd.Series([3, None], dtype=object), "Integer")
    assert str(whole.dtype) == "Int64" and whole[0] == 3 and whole[1] is pd.NA
    truth = sweep_worker.typed_summary(pd.Series([True, False, None, pd.NA, math.nan],
                                                 dtype=object), "Boolean")
    assert str(truth.dtype) == "boolean"
    assert list(truth[:2]) == [True, False] and truth[2:].isna().all()
    text = sweep_worker.typed_summary(pd.Series(["done", None], dtype=object), "String")
    assert list(text) == ["done", None]


# -- which metric set applies ----------------------------------------------------------

def test_the_metric_set_given_default_or_none(tmp_path: Path) -> None:
    default = ("gadget", tmp_path / "gadget.metrics")
    default[1].write_text("p = max(a.x)\n")
    mine = tmp_path / "mine.metrics"
    given = choose_metric_set(True, [mine], default, True)
    assert (given.applied, given.files) == ("given", (str(mine.resolve()),))
    assert choose_metric_set(True, [], default, False).applied == "given"  # an expression
    chosen = choose_metric_set(False, [], default, True)
    assert (chosen.applied, chosen.product, chosen.files) == (
        "default", "gadget", (str(default[1].resolve()),))
    assert choose_metric_set(False, [], default, False) == MetricSet("none", "--metrics none")
    assert choose_metric_set(False, [], None, True).applied == "none"
    # a resumed sweep whose sweep.json predates metric sets gets none; a newer one its set
    assert choose_metric_set(False, [], default, True, {"metrics": []}).applied == "none"
    assert choose_metric_set(False, [], default, True,
                             {"metric_set": chosen.as_dict()}).applied == "default"
    for before in (given, MetricSet("none", "--metrics none")):
        resumed = choose_metric_set(False, [], default, True, {"metric_set": before.as_dict()})
        assert resumed == MetricSet("none", "--resume of a sweep computed without a "
                                            "default set")
    assert MetricSet.from_dict({**chosen.as_dict(), "count": 3}) == chosen
    with pytest.raises(UsageError, match=r"gone.metrics: the default metric file of product "
                       r"'gadget' does not exist \(give --metric, --metrics FILE or "
                       r"--metrics none\)"):
        choose_metric_set(False, [], ("gadget", tmp_path / "gone.metrics"), True)


def test_a_default_set_leaves_out_what_the_run_does_not_cover() -> None:
    metrics = [parse_metric("a=max(x.y)"), parse_metric("b=range(x.y, window=5:10)"),
               parse_metric("c=at(x.y, 12)"), parse_metric("d=final(x.y, window=:4)")]
    default = MetricSet("default", "the default set of product 'p'", ("f",), "p")
    kept, fitted = fit_to_run(default, metrics, 0.0, 6.0)
    assert [m.name for m in kept] == ["a", "d"] and fitted.dropped == ("b", "c")
    assert "2 left out, the run does not cover a time they read: b, c" in fitted.text(2)
    given = MetricSet("given", "given with --metric/--metrics")
    assert fit_to_run(given, metrics, 0.0, 6.0) == (metrics, given)  # refused later


def test_the_default_set_belongs_to_the_products_archive_only(
        product: Product, tmp_path: Path) -> None:
    assert product_default_metrics(product.archive) == ("probe", product.default_metrics)
    copy = tmp_path / "probe.ssp"
    copy.write_bytes(Path(product.archive).read_bytes())
    assert product_default_metrics(copy) is None
    assert product_default_metrics(Path(product.archive).parent) is None


def test_arm2_registers_its_default_set(arm2_ssp: Path) -> None:
    """arm2's product names ssp/arm2/default.metrics, and every metric of it fits the
    system over the SSD's run (what a sweep checks before it starts)."""
    from orchestrator.run import assemble_checked, time_span
    from orchestrator.settings import RunSettings
    from orchestrator.ssp.reader import open_ssp
    from orchestrator.study.metrics import check_metrics
    from orchestrator.system import unit_name

    found = product_default_metrics(REPO / "ssp" / "arm2.ssp")
    assert found == ("arm2", REPO / "ssp" / "arm2" / "default.metrics")
    metrics = read_metric_file(found[1])
    with open_ssp(arm2_ssp) as desc:
        system = assemble_checked(desc, RunSettings())
        start, stop = time_span(desc, RunSettings())
    outputs = {f"{c}.{v}": unit_name(system.components[c].variables[v])
               for c, v in system.columns()}
    check_metrics(metrics, outputs, start_time=start, stop_time=stop)
    assert {"peak_U_rotation", "track_err_vertical", "rest_time"} <= {m.name for m in metrics}


def test_the_command_line_turns_the_default_set_off_with_none(tmp_path: Path) -> None:
    """``--metrics none`` is no file: it asks for no metric set; ``./none`` is a file."""
    seen: dict[str, object] = {}

    def fake_sweep(*args: object, **kwargs: object) -> None:
        seen.update(kwargs)

    parser = cli._parser()
    for words, files, default in (([], [], True),
                                  (["--metrics", "none"], [], False),
                                  (["--metrics", "m.metrics"], [Path("m.metrics")], True),
                                  (["--metrics", "./none"], [Path("none")], True)):
        args = parser.parse_args(["sweep", "s.ssp", "-o", str(tmp_path), *words])
        sweep_cli._sweep_counted(args, fake_sweep, lambda row: None)
        assert (seen["metric_files"], seen["default_metrics"]) == (files, default), words


# -- sweeps on a cluster ---------------------------------------------------------------

def test_a_sweep_of_the_archive_computes_the_default_set_and_the_summary(
        product: Product, cluster: str, tmp_path: Path) -> None:
    out = tmp_path / "study"
    table = orchestrator.sweep(product.archive, grid={"probe.limit": [1.5, 100]},
                               scheduler=cluster, output_dir=out)
    assert list(table.columns[:6]) == ["case", "case_id", "probe.limit", "peak",
                                       *list(PROBE_COLUMNS)[:2]]
    assert list(table["peak"]) == [2.0, 2.0]  # measured: exact
    assert list(table["any(probe.over)"]) == [True, False]
    assert str(table["any(probe.over)"].dtype) == "boolean"
    assert list(table["max(probe.hidden)"]) == [20.0, 20.0]
    units = {name: unit for name, (_, unit) in PROBE_COLUMNS.items()} | {"peak": "m"}
    for found in (table.attrs["units"], read_sweep_table(out).attrs["units"],
                  json.loads((out / "cases.units.json").read_text())):
        assert {n: found[n] for n in units} == units
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["metrics"] == [{"name": "peak", "expression": "max(probe.ramp)"}]
    assert manifest["metric_set"] == {
        "applied": "default", "reason": "the default set of product 'probe'",
        "files": [str(Path(product.default_metrics).resolve())], "product": "probe",
        "dropped": ["late"]}
    assert manifest["summary_columns"] == list(PROBE_COLUMNS)
    assert table.attrs["metric_set"]["count"] == 1
    # the CSV holds the same values (17 digits: exact)
    csv = pd.read_csv(out / "cases.csv")
    assert np.array_equal(csv["max(probe.ramp)"], table["max(probe.ramp)"])

    given = orchestrator.sweep(product.archive, metrics=["end=final(probe.elapsed)"],
                               scheduler=cluster)
    assert "peak" not in given.columns and list(given["end"]) == [1.0]
    assert given.attrs["metric_set"]["applied"] == "given"
    none = orchestrator.sweep(product.archive, default_metrics=False, scheduler=cluster)
    assert none.attrs["metric_set"] == {**MetricSet("none", "--metrics none").as_dict(),
                                        "count": 0}
    assert "peak" not in none.columns and list(none["probe.elapsed"]) == [1.0]


def test_resume_continues_a_table_from_before_and_after_summary_columns(
        product: Product, cluster: str, tmp_path: Path) -> None:
    """A table written before sweeps had summary columns or metric sets (made here by
    taking them out of a new one): resuming it applies no default set to the new case
    (the old rows have none) and fills the old row's summary values from its run
    record; resuming the result again runs nothing and keeps every value."""
    out = tmp_path / "old"
    first = orchestrator.sweep(product.archive, grid={"probe.limit": [1.5]},
                               default_metrics=False, scheduler=cluster, output_dir=out)
    old = first.drop(columns=list(PROBE_COLUMNS))
    arrow = pa.Table.from_pandas(old, preserve_index=False)
    units = json.dumps({n: u for n, u in first.attrs["units"].items()
                        if n not in PROBE_COLUMNS})
    pq.write_table(arrow.replace_schema_metadata({b"orchestrator.ssp.units": units.encode()}),
                   out / "cases.parquet")
    manifest = json.loads((out / "sweep.json").read_text())
    for key in ("metric_set", "summary_columns"):
        del manifest[key]
    (out / "sweep.json").write_text(json.dumps(manifest))

    resumed = orchestrator.sweep(product.archive, grid={"probe.limit": [1.5, 100]},
                                 scheduler=cluster, output_dir=out, resume=True)
    assert resumed.attrs["metric_set"]["applied"] == "none"
    assert "peak" not in resumed.columns
    assert list(resumed["case_id"])[0] == first["case_id"].iloc[0]
    for name in PROBE_COLUMNS:  # the old row's from its record equal the first table's
        assert resumed[name].iloc[0] == first[name].iloc[0], name
    assert list(resumed["any(probe.over)"]) == [True, False]
    assert resumed["max(probe.ramp)"].iloc[1] == 2.0

    ran: list[object] = []
    again = orchestrator.sweep(product.archive, grid={"probe.limit": [1.5, 100]},
                               scheduler=cluster, output_dir=out, resume=True,
                               on_case=ran.append)
    assert ran == []
    pd.testing.assert_frame_equal(again[list(PROBE_COLUMNS)], resumed[list(PROBE_COLUMNS)])
    with pytest.raises(UsageError, match=r"the metrics differ .* resume with the same "
                       r"metrics \(its metric set: --resume of a sweep computed without "
                       r"a default set\)"):
        orchestrator.sweep(product.archive, grid={"probe.limit": [1.5, 100]},
                           metrics=["p=max(probe.ramp)"], scheduler=cluster,
                           output_dir=out, resume=True)


def test_the_summary_line_says_which_metric_set_was_applied(
        product: Product, cluster: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    for words, line in (
            ([], f"metrics: 1 from the default set of product 'probe' "
                 f"({Path(product.default_metrics).resolve()}; --metrics none turns it "
                 "off); 1 left out, the run does not cover a time they read: late"),
            (["--metrics", "none"], "metrics: none (--metrics none)")):
        out = tmp_path / f"cli{len(words)}"
        code = cli.main(["sweep", str(product.archive), "-o", str(out), "--scheduler",
                         cluster, *words])
        assert code == 0
        assert line in capsys.readouterr().out.splitlines()
