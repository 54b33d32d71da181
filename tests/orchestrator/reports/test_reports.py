"""Interactive HTML reports (orchestrator/reports, docs/reports.md): what the pages hold,
the command line and the Python API that write them, and a real browser (headless
Chromium) that runs their scripts and draws them."""

from __future__ import annotations

import base64
import csv
import gzip
import html
import json
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import orchestrator
from orchestrator.cli import main
from orchestrator.reports.timeseries import MAX_POINTS, extremes
from orchestrator.study.sweep import read_sweep_table
from tests.support.ssp_helpers import component, connection, inline_parameters, write_ssd
from tests.support.summary_system import build_fmus, probe, system_folder

pytestmark = pytest.mark.integration

BIN = Path(sys.executable).parent
CHROMIUM = Path("/usr/bin/chromium")
WARN_EVERY = 0.05  # s: the probe warns in the 4 steps that cross 0.05, 0.1, 0.15, 0.2
EVENT = 0.125  # s: an extra communication point


@pytest.fixture(scope="module")
def system(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """ramp -> gain -> integrator beside a warning probe (step 0.01 s, stop 0.2 s)."""
    tmp = tmp_path_factory.mktemp("reports")
    folder = system_folder(tmp, build_fmus(tmp / "fmus"))
    write_ssd(folder, [component("ramp", "CoRamp"),
                       component("gain", "CoGain", bindings=inline_parameters({"k": 2.0})),
                       component("integrator", "CoIntegrator"),
                       probe(warn_every=WARN_EVERY, limit=0.12)],
              [connection("ramp.y", "gain.u"), connection("gain.y", "integrator.u")],
              stop_time=0.2, step_size=0.01)
    return folder


@pytest.fixture(scope="module")
def run(system: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """``orchestrate SYSTEM -o out.csv --report run.html --event-time 0.125``."""
    out = tmp_path_factory.mktemp("run")
    code = main(["run", str(system), "-o", str(out / "out.csv"), "-q", "--report",
                 str(out / "run.html"), "--event-time", str(EVENT)])
    assert code == 0
    return out / "out.csv", out / "run.html"


def unpack(page: str, element: str) -> bytes:
    """The bytes a report keeps packed (gzip, base64) in ``<script id=element>``."""
    found = re.search(rf'<script type="application/gzip-base64" id="{element}"[^>]*>'
                      r"([A-Za-z0-9+/=]*)</script>", page)
    assert found, element
    return gzip.decompress(base64.b64decode(found.group(1)))


def meta_of(path: Path) -> dict[str, Any]:
    return json.loads(unpack(path.read_text(), "report-meta"))


def array(page_path: Path, reference: dict[str, int]) -> np.ndarray:
    """An array a trace refers to (``{"$a": k}``), read from the page's blob."""
    page = page_path.read_text()
    offset, length, kind = json.loads(unpack(page, "report-meta"))["arrays"][reference["$a"]]
    blob = unpack(page, "report-blob")
    return np.frombuffer(blob, dtype="<" + kind, count=length, offset=offset)


def self_contained(page: str) -> None:
    """Nothing the page loads from elsewhere: no script or style source, no link."""
    assert not re.search(r"<script[^>]*\ssrc=", page)
    assert "<link" not in page and "@import" not in page
    library = unpack(page, "report-plotly").decode()
    from plotly.offline import get_plotlyjs

    assert library == get_plotlyjs()  # the whole of plotly.js, inline


def test_run_report_has_every_column_events_warnings_and_the_record(run) -> None:
    csv_path, page_path = run
    page = page_path.read_text()
    self_contained(page)
    record = json.loads(csv_path.with_suffix(".run.json").read_text())
    meta = meta_of(page_path)
    figures = {f["id"]: f for f in meta["figures"]}
    # A figure per component, in column order, after the timeline.
    titles = [f["layout"]["title"]["text"] for f in meta["figures"][1:]]
    assert titles == ["<b>ramp</b>", "<b>gain</b>", "<b>integrator</b>", "<b>probe</b>"]
    with csv_path.open() as stream:
        header = next(csv.reader(stream))[1:]
    drawn = {}
    for figure in meta["figures"][1:]:
        component_name = figure["layout"]["title"]["text"][3:-4]
        for trace in figure["data"]:
            drawn[f"{component_name}.{trace['name']}"] = trace
    assert sorted(drawn) == sorted(header)  # every column, each once
    units = {c["name"]: c.get("unit") for c in record["columns"]}
    for name, trace in drawn.items():
        unit = units[name]
        assert (f" {unit}<extra>" in trace["hovertemplate"]) == bool(unit), name
    # The values drawn are the CSV's (float32: 7 digits).
    with csv_path.open() as stream:
        rows = list(csv.reader(stream))[1:]
    column = header.index("integrator.x")
    expected = np.array([float(r[column + 1]) for r in rows])
    assert np.allclose(array(page_path, drawn["integrator.x"]["y"]), expected, rtol=1e-6)
    # A Boolean holds its value until it changes; a Real is a line.
    assert drawn["probe.over"]["line"]["shape"] == "hv"
    assert "shape" not in drawn["probe.ramp"]["line"]
    # Event time and warnings: lines across every figure, named in the timeline.
    warning_times = sorted(e["time"] for entry in record["warnings"]["components"].values()
                           for e in entry["entries"])
    assert len(warning_times) == 4
    for figure in meta["figures"]:
        lines = sorted(s["x0"] for s in figure["layout"].get("shapes", [])
                       if s["yref"] == "paper")
        if figure["id"] != "timeline":
            assert lines == sorted([*record["event_times"], *warning_times])
    assert EVENT in record["event_times"]
    timeline = figures["timeline"]
    kinds = {t["name"]: t for t in timeline["data"]}
    assert set(kinds) == {"event times", "FMU warnings"}
    assert all("probe: warning:" in text for text in kinds["FMU warnings"]["text"])
    # The record's summary: status, verdict, steps, summary values, warnings, parameters.
    assert "completed</span>" in page and f"{record['verdict']}</span>" in page
    assert f"<th>steps</th><td>{record['steps']}</td>" in page
    assert "peak ramp" in page and "lowest dip" in page
    assert page.count("probe</td><td>warning</td>") == 4
    assert "Parameters (" in page


def test_long_runs_keep_every_extreme() -> None:
    """Min/max decimation: a spike in a long column survives, the count is bounded."""
    rng = np.random.default_rng(1)
    values = rng.normal(size=100_003)
    values[54_321] = 40.0
    values[7] = -40.0
    values[90_000:90_010] = np.nan
    kept = extremes(values, MAX_POINTS // 2)
    assert 54_321 in kept and 7 in kept and 0 in kept and 100_002 in kept
    assert kept.size <= MAX_POINTS + 2
    assert np.all(np.diff(kept) > 0)
    assert np.array_equal(extremes(values[:MAX_POINTS], MAX_POINTS // 2),
                          np.arange(MAX_POINTS))


def test_a_failed_run_is_reported_with_its_failure(system: Path, tmp_path: Path) -> None:
    page_path = tmp_path / "failed.html"
    with pytest.raises(orchestrator.SimulationError) as caught:
        orchestrator.simulate(system, parameters={"integrator.fail_at": 0.1},
                              report=page_path)
    partial = caught.value.result
    meta = meta_of(page_path)
    failure = [t for t in meta["figures"][0]["data"] if t["name"] == "failure"]
    assert len(failure) == 1 and "integrator" in failure[0]["text"][0]
    red = [s for s in meta["figures"][1]["layout"]["shapes"] if s["line"]["width"] == 2]
    assert [s["x0"] for s in red] == [partial.record["end_time"]]
    assert "failed</span>" in page_path.read_text()


def test_compare_report_puts_failing_columns_first(run, tmp_path: Path) -> None:
    csv_path, _ = run
    reference = tmp_path / "reference.csv"
    with csv_path.open() as stream:
        rows = list(csv.reader(stream))
    at = rows[0].index("integrator.x")
    for row in rows[1:]:
        row[at] = repr(float(row[at]) * 1.01)  # 1 % off: outside the default band
    with reference.open("w", newline="") as stream:
        csv.writer(stream).writerows(rows)
    page_path = tmp_path / "compare.html"
    done = subprocess.run([str(BIN / "orchestrate"), "compare", str(csv_path),
                           str(reference), "--report", str(page_path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 1, done.stderr
    assert done.stdout.splitlines()[-1] == f"report: {page_path}"
    page = page_path.read_text()
    self_contained(page)
    meta = meta_of(page_path)
    first, *others = meta["figures"]
    assert first["layout"]["title"]["text"].startswith("<b>integrator.x</b> [no unit]: FAIL")
    assert all(": PASS;" in f["layout"]["title"]["text"] for f in others)
    assert len(others) == len(rows[0]) - 2
    names = [t.get("name") for t in first["data"]]
    assert {"band", "reference", "result", "result - reference"} <= set(names)
    band = first["data"][1]
    assert band["fill"] == "tonexty"
    upper = array(page_path, band["y"])
    ref = array(page_path, first["data"][2]["y"])
    assert np.all(upper >= ref)
    outside = next(t for t in first["data"] if str(t.get("name")).startswith("outside"))
    assert array(page_path, outside["x"]).size > 0
    assert "FAIL" in page and "orchestrate compare" in page


def test_bad_report_paths_are_one_line_errors(system: Path, run, tmp_path: Path) -> None:
    csv_path, _ = run
    done = subprocess.run([str(BIN / "orchestrate"), str(system), "-o",
                           str(tmp_path / "r.csv"), "--report", str(tmp_path / "r.png")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr == (f"orchestrate: error: --report {tmp_path / 'r.png'}: a report is "
                           "an HTML page; give a name ending in .html (e.g. r.html)\n")
    assert not (tmp_path / "r.csv").exists()  # refused before the run
    both = tmp_path / "both.html"
    assert main(["run", str(system), "-o", str(both), "--report", str(both), "-q"]) == 2
    assert not both.exists()
    inside = tmp_path / "sub.html"
    inside.mkdir()
    with pytest.raises(orchestrator.UsageError, match="sub.html: is a folder"):
        orchestrator.compare(csv_path, csv_path, report=inside)
    with pytest.raises(orchestrator.UsageError, match=r"report .*r\.txt: a report is an"):
        orchestrator.simulate(system, report=tmp_path / "r.txt")


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as local:
        yield local.scheduler_address


@pytest.fixture(scope="module")
def swept(system: Path, cluster: str, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A sweep of 4 cases (2 fail at t = 0.15 s) by the command line: DIR/report.html."""
    out = tmp_path_factory.mktemp("sweep") / "study"
    done = subprocess.run([str(BIN / "orchestrate"), "sweep", str(system), "-o", str(out),
                           "--grid", "gain.k=1,3", "--grid", "integrator.fail_at=0,0.15",
                           "--metric", "x_end=final(integrator.x)", "--scheduler", cluster],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 1, done.stderr  # two cases failed
    assert f"report: {out / 'report.html'}" in done.stdout.splitlines()
    return out


def test_sweep_report_has_the_table_and_metrics_against_parameters(swept: Path) -> None:
    page_path = swept / "report.html"
    page = page_path.read_text()
    self_contained(page)
    meta = meta_of(page_path)
    table = read_sweep_table(swept)
    spec = meta["table"]
    assert [c["name"] for c in spec["columns"]] == list(table.columns)
    assert len(spec["rows"]) == len(table) == 4
    failed = [str(s) != "completed" for s in table["status"]]
    assert [c == "failed" for c in spec["classes"]] == failed and sum(failed) == 2
    assert table.attrs["parameters"] == ["gain.k", "integrator.fail_at"]
    assert "x_end" in table.attrs["metrics"]
    (figure,) = meta["figures"]
    assert figure["points"]
    # Every case appears once per panel: metrics rows and the verdict row.
    panels: dict[tuple[str, str], list[int]] = {}
    for trace in figure["data"]:
        rows = array(page_path, trace["customdata"]).astype(int).tolist()
        panels.setdefault((trace["xaxis"], trace["yaxis"]), []).extend(rows)
    panel_count = len(table.attrs["parameters"]) * (len(table.attrs["metrics"]) + 1)
    assert len(panels) == panel_count
    assert all(sorted(rows) == [0, 1, 2, 3] for rows in panels.values())
    verdicts = [t for t in figure["data"] if t["y"] in (["failed"] * 2, ["warnings"] * 2,
                                                        ["passed"] * 2)]
    assert {t["name"] for t in verdicts} == {"failed", t_name(table)}


def t_name(table: Any) -> str:
    """The class of the cases that did not fail (warnings: the probe warns)."""
    verdicts = set(table.loc[table["status"] == "completed", "verdict"])
    assert len(verdicts) == 1
    return "warnings" if verdicts == {"warnings"} else "passed"


def test_python_objects_show_their_reports_in_a_notebook(system: Path, run, swept: Path,
                                                         tmp_path: Path) -> None:
    csv_path, _ = run
    result = orchestrator.simulate(system, stop_time=0.05)
    check = orchestrator.compare(result, csv_path, allow_partial=True)
    table = read_sweep_table(swept)
    for shown in (result, check, table):
        frame = shown._repr_html_()
        found = re.fullmatch(r'<iframe srcdoc="([^"]*)" sandbox="allow-scripts" .*</iframe>',
                             frame, re.S)
        assert found, frame[:200]
        page = html.unescape(found.group(1))  # the whole page, quoted for the attribute
        assert page.startswith("<!DOCTYPE html>") and page.endswith("</html>\n")
        self_contained(page)
    assert type(table).__name__ == "SweepTable"
    assert type(table[table["case"] > 1]).__name__ == "DataFrame"  # a selection is plain
    for shown, name in ((result, "r.html"), (check, "c.html"), (table, "t.html")):
        written = shown.save_report(tmp_path / name)
        assert written == tmp_path / name and "report-meta" in written.read_text()
    with pytest.raises(orchestrator.UsageError, match="path .*t.csv: a report is an HTML"):
        table.save_report(tmp_path / "t.csv")


# -- a real browser ---------------------------------------------------------------------

def _chromium(page: Path, tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    profile = tmp_path / f"profile-{len(list(tmp_path.iterdir()))}"
    profile.mkdir()
    return subprocess.run(
        [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
         "--no-first-run", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", f"--user-data-dir={profile}", "--window-size=1280,1800",
         "--virtual-time-budget=20000", *args, page.as_uri()],
        capture_output=True, text=True, timeout=180)


@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs /usr/bin/chromium")
@pytest.mark.parametrize("kind", ["run", "compare", "sweep"])
def test_a_browser_draws_each_report(kind: str, run, swept: Path,
                                     tmp_path: Path) -> None:
    """Chromium runs the page's scripts: plotly's own elements are in the DOM (not in
    the file), and a screenshot is not blank."""
    from PIL import Image

    csv_path, run_page = run
    if kind == "run":
        page = run_page
    elif kind == "compare":
        page = orchestrator.compare(csv_path, csv_path).save_report(tmp_path / "c.html")
    else:
        page = swept / "report.html"
    static = page.read_text()
    assert 'class="main-svg"' not in static and "js-plotly-plot" not in static
    done = _chromium(page, tmp_path, "--dump-dom")
    assert done.returncode == 0, done.stderr[-2000:]
    dom = done.stdout
    drawn = dom.count('class="plot-container plotly"')
    assert drawn >= {"run": 3, "compare": 2, "sweep": 1}[kind], dom[-3000:]
    assert 'class="main-svg"' in dom and 'class="scatterlayer' in dom
    assert 'id="report-status"' not in dom  # the "plots are drawn by scripts" note is gone
    if kind == "sweep":
        assert dom.count('<tr class="case-failed">') == 2  # rows the script made
    shot = tmp_path / f"{kind}.png"
    done = _chromium(page, tmp_path, f"--screenshot={shot}")
    assert done.returncode == 0 and shot.exists(), done.stderr[-2000:]
    pixels = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert pixels.shape == (1800, 1280)
    assert pixels.std() > 20  # a blank or one-colour page is far below


def test_ci_installs_chromium_before_the_tests() -> None:
    """The browser test needs the Debian package: .ci/run installs it (CI runs as root)
    before pytest runs."""
    ci = (Path(__file__).resolve().parents[3] / ".ci" / "run").read_text()
    install = ci.index("apt-get install -y chromium")
    assert install < ci.index("-m pytest")
    assert "/usr/bin/chromium" in ci[:install]
