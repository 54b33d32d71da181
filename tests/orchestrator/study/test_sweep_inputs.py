"""What a sweep is pointed at must be what it claims: a table to resume must be a sweep
table, a scheduler must be a dask scheduler. Anything else is one line and exit 2."""

from __future__ import annotations

import contextlib
import json
import re
import socket
from collections.abc import Callable, Iterator
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from orchestrator.errors import UsageError
from orchestrator.study.cluster import check_scheduler, scheduler_address
from orchestrator.study.sweep import _read_manifest
from orchestrator.study.table import TABLE, read_sweep_table
from tests.support.fakes import greeting_server

GOOD = {"case": [0, 1], "case_id": ["a" * 16, "b" * 16], "status": ["completed"] * 2,
        "verdict": ["passed"] * 2}


def write_parquet(folder: Path, columns: dict[str, list[object]],
                  metadata: dict[bytes, bytes] | None = None) -> Path:
    table = pa.table(columns)
    if metadata is not None:
        table = table.replace_schema_metadata(metadata)
    pq.write_table(table, folder / TABLE)
    return folder


def test_a_sweep_table_reads_back_with_its_units(tmp_path: Path) -> None:
    write_parquet(tmp_path, GOOD, {b"orchestrator.ssp.units": b'{"x": "m", "y": null}'})
    frame = read_sweep_table(tmp_path)
    assert list(frame["case_id"]) == GOOD["case_id"]
    assert frame.attrs["units"] == {"x": "m", "y": None}
    # an empty table (a sweep interrupted before any case finished) is a sweep table
    write_parquet(tmp_path, {n: pa.array([], pa.string()) for n in GOOD})
    assert read_sweep_table(tmp_path).empty


@pytest.mark.parametrize(("columns", "message"), [
    ({"a": [1, 2]}, "not a sweep table (no column 'case')"),
    ({k: v for k, v in GOOD.items() if k != "verdict"}, "no column 'verdict'"),
    ({**GOOD, "case": ["0", "1"]}, "column 'case' does not hold a whole number in every row"),
    ({**GOOD, "case_id": [1, 2]}, "column 'case_id' does not hold text in every row"),
    ({**GOOD, "status": ["completed", None]}, "column 'status' does not hold text"),
])
def test_a_foreign_parquet_file_is_not_a_sweep_table(tmp_path: Path, columns: dict,
                                                     message: str) -> None:
    write_parquet(tmp_path, columns)
    with pytest.raises(UsageError, match=rf"^{re.escape(str(tmp_path / TABLE))}: .*"
                                         rf"{re.escape(message)}"):
        read_sweep_table(tmp_path)


@pytest.mark.parametrize("units", [b"{not json", b"[1, 2]", b'{"x": 3}', b'"m"'])
def test_damaged_units_metadata_is_named(tmp_path: Path, units: bytes) -> None:
    write_parquet(tmp_path, GOOD, {b"orchestrator.ssp.units": units})
    with pytest.raises(UsageError, match="damaged metadata: 'orchestrator.ssp.units' is not"):
        read_sweep_table(tmp_path)


def test_a_file_that_is_no_parquet_is_named(tmp_path: Path) -> None:
    (tmp_path / TABLE).write_bytes(b"PAR1 garbage")
    with pytest.raises(UsageError, match="not a readable sweep table"):
        read_sweep_table(tmp_path)


@pytest.mark.parametrize(("text", "message"), [
    ("{", "damaged sweep manifest"), ("[1]", "damaged sweep manifest (not a JSON object)"),
    (b"\xff\xfe", "damaged sweep manifest")])
def test_a_damaged_manifest_is_refused(tmp_path: Path, text: str | bytes,
                                       message: str) -> None:
    assert _read_manifest(tmp_path) is None  # none at all: a sweep never started here
    target = tmp_path / "sweep.json"
    target.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(UsageError, match=re.escape(message)):
        _read_manifest(tmp_path)
    target.write_text('{"metrics": []}')
    assert _read_manifest(tmp_path) == {"metrics": []}


# -- schedulers -----------------------------------------------------------------------

@pytest.mark.parametrize(("text", "message"), [
    ("nope", "not a dask scheduler file (Expecting value"),
    ("[1, 2]", "expected a JSON object with an 'address'"),
    ('{"address": 5}', "expected a JSON object with an 'address'"),
    ('{"address": "  "}', "expected a JSON object with an 'address'"),
    ("{}", "expected a JSON object with an 'address'")])
def test_a_scheduler_file_must_name_an_address(tmp_path: Path, text: str,
                                               message: str) -> None:
    path = tmp_path / "scheduler.json"
    path.write_text(text)
    with pytest.raises(UsageError, match=rf"^--scheduler {re.escape(str(path))}: .*"
                                         rf"{re.escape(message)}"):
        scheduler_address(str(path))
    path.write_text(json.dumps({"address": " tcp://10.0.0.1:8786 ", "id": "x"}))
    assert scheduler_address(str(path)) == "tcp://10.0.0.1:8786"
    assert scheduler_address("tcp://host:1") == "tcp://host:1"  # not a file: an address


def test_a_huge_scheduler_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "big.json"
    path.write_bytes(b" " * ((1 << 20) + 1))
    with pytest.raises(UsageError, match="larger than 1048576 bytes"):
        scheduler_address(str(path))


@pytest.fixture
def server() -> Iterator[Callable[..., str]]:
    """Starts :func:`tests.support.fakes.greeting_server`s; ``tcp://`` addresses, closed at
    the end."""
    with contextlib.ExitStack() as stack:
        def start(greeting: bytes | None, hold: bool = True) -> str:
            port = stack.enter_context(greeting_server(greeting, hold))
            return f"tcp://127.0.0.1:{port}"

        yield start


def test_a_silent_server_is_no_scheduler(server: Callable[..., str]) -> None:
    address = server(None)  # an HTTP server waits for the request: says nothing first
    with pytest.raises(UsageError, match=rf"^--scheduler {address}: no dask scheduler "
                                         r"answered within 0.5 s"):
        check_scheduler(address, timeout=0.5)


def test_a_server_of_another_protocol_is_no_scheduler(
        server: Callable[..., str]) -> None:
    address = server(b"SSH-2.0-OpenSSH_9.6\r\n")
    with pytest.raises(UsageError, match=r"not a dask scheduler \(its first bytes "
                                         r"b'SSH-2.0-' are no dask greeting\)"):
        check_scheduler(address, timeout=5)
    short = server(b"abc", hold=False)
    with pytest.raises(UsageError, match="closed the connection without the greeting"):
        check_scheduler(short.replace("tcp://", ""), timeout=5)  # bare host:port probed


def test_a_greeting_of_a_plausible_length_passes(server: Callable[..., str]
                                                 ) -> None:
    check_scheduler(server((1 << 20).to_bytes(8, "little")), timeout=5)  # the limit itself
    with pytest.raises(UsageError, match="not a dask scheduler"):
        check_scheduler(server(((1 << 20) + 1).to_bytes(8, "little")), timeout=5)


def test_nothing_listening_and_bad_addresses(tmp_path: Path) -> None:
    free = socket.create_server(("127.0.0.1", 0))
    port = free.getsockname()[1]
    free.close()
    with pytest.raises(UsageError, match=f"--scheduler tcp://127.0.0.1:{port}: cannot "
                                         "connect"):
        check_scheduler(f"tcp://127.0.0.1:{port}", timeout=5)
    with pytest.raises(UsageError, match="not a scheduler address"):
        check_scheduler("tcp://host:abc")
    check_scheduler("tls://nowhere.invalid:1")  # other transports are left to dask


def test_a_real_dask_scheduler_passes_the_probe() -> None:
    from distributed import LocalCluster

    with LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster:
        check_scheduler(cluster.scheduler_address, timeout=10)
