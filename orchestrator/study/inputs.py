"""A sweep's inputs as the Python API and the command line give them: the archive
packed for the workers, the grid, case and distribution texts, the metrics and
conditions, the case values' and parameters' kinds."""

from __future__ import annotations

import io
import os
import zipfile
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import UsageError
from .cases import Case, value_text
from .table import (
    RESERVED,
)

if TYPE_CHECKING:  # pragma: no cover

    from .metrics import Metric



def packed_system(path: Path) -> tuple[str, bytes]:
    """(file name, bytes) of the system as one ``.ssp`` archive: an archive as it is; an
    SSP folder (or the folder of an ``.ssd``) as its SSD and the files the SSD references,
    packed in memory with fixed timestamps, so that the same files give the same bytes
    (and the same case ids) whatever else the folder holds."""
    from ..ssp.archive import referenced_sources

    if path.is_file() and path.suffix.lower() != ".ssd":
        return path.name, path.read_bytes()
    ssd = path / "SystemStructure.ssd" if path.is_dir() else path
    folder = ssd.parent
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as packed:
        members = [("SystemStructure.ssd", ssd)]
        members += [(name, folder / name) for name in sorted(referenced_sources(ssd))]
        for name, file in members:
            if not file.is_file():
                continue  # the client's check has named what is missing
            info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            packed.writestr(info, file.read_bytes())
    return f"{folder.name or 'system'}.ssp", buffer.getvalue()


def as_overrides(parameters: Mapping[str, Any] | Sequence[tuple[str, Any]] | None
                  ) -> tuple[tuple[str, str], ...]:
    if isinstance(parameters, (str, bytes)):
        raise UsageError(f"parameters: {parameters!r} is not a mapping of INSTANCE.VARIABLE "
                         "to value (e.g. {'gain.k': 2})")
    if not parameters:
        return ()
    pairs = parameters.items() if isinstance(parameters, Mapping) else parameters
    found = []
    for name, value in pairs:
        if not isinstance(name, str) or "." not in name:
            raise UsageError(f"parameters: {name!r} is not 'INSTANCE.VARIABLE'")
        found.append((name.strip(), value if isinstance(value, str) else value_text(value)))
    return tuple(found)


def grid_specs(grid: Mapping[str, Any] | Sequence[str] | None) -> list[str]:
    """``{"a.b": [1, 2]}`` or ``{"a.b": "0:1:5"}`` or ``["a.b=1,2"]`` -> spec strings."""
    if not grid:
        return []
    if isinstance(grid, Mapping):
        specs = []
        for name, values in grid.items():
            if isinstance(values, str):
                specs.append(f"{name}={values}")
            else:
                texts = [value_text(v) for v in values]
                if any("," in t for t in texts):
                    raise UsageError(f"grid {name}: a value holds a comma; give the cases "
                                     "as a list of dicts instead")
                specs.append(f"{name}={','.join(texts)}")
        return specs
    return [str(spec) for spec in grid]


def case_source(cases: Any) -> tuple[Path | None, list[tuple[str, dict[str, str]]] | None]:
    """A case file path, or a list of dicts / a DataFrame of cases."""
    if cases is None:
        return None, None
    if isinstance(cases, (str, os.PathLike)):
        from ..settings import path_argument

        return path_argument("cases", cases), None
    rows = cases.to_dict("records") if hasattr(cases, "to_dict") else list(cases)
    found = []
    for k, row in enumerate(rows):
        if not isinstance(row, Mapping):
            raise UsageError(f"cases[{k}]: {type(row).__name__} is not a mapping of "
                             "INSTANCE.VARIABLE to value")
        found.append((f"cases[{k}]", {str(n): v if isinstance(v, str) else value_text(v)
                                      for n, v in row.items()}))
    if not found:
        raise UsageError("cases: no case given")
    return None, found


def given_metrics(metrics: Iterable[Any], metric_files: Iterable[Path | str]) -> list[Metric]:
    from .metrics import Metric, parse_metric, read_metric_file

    found: list[Metric] = []
    for path in metric_files:
        found += read_metric_file(Path(path))
    for item in metrics:
        found.append(item if isinstance(item, Metric) else parse_metric(str(item)))
    names = [m.name for m in found]
    for metric in found:
        if names.count(metric.name) > 1:
            raise UsageError(f"{metric.source}: metric '{metric.name}' is defined twice")
        if metric.name in RESERVED or "." in metric.name:
            raise UsageError(f"{metric.source}: metric name '{metric.name}' is a column of "
                             "the table itself (choose another name)")
    return found


def fail_conditions(fail_if: Sequence[str] | str, metrics: Sequence[Metric]) -> list[Metric]:
    """``--fail-if`` conditions, parsed; they may name ``metrics``."""
    from .metrics import parse_condition

    if isinstance(fail_if, str):
        fail_if = [fail_if]
    return [parse_condition(str(text), definitions=metrics) for text in fail_if]


def label_kinds(cases: Sequence[Case], labels: Sequence[str]
                 ) -> dict[str, tuple[str, str | None]]:
    """Per case value of the sweep's own (no variable): ``Real`` when every value is a
    number, else ``String``; no unit."""
    from ..values import parse_decimal

    kinds: dict[str, tuple[str, str | None]] = {}
    for label in labels:
        texts = [dict(c.labels).get(label) for c in cases]
        try:
            for text in texts:
                if text is not None:
                    parse_decimal(text)
            kinds[label] = ("Real", None)
        except ValueError:
            kinds[label] = ("String", None)
    return kinds


def parameter_kinds(system: Any, names: Iterable[str]) -> dict[str, tuple[str, str | None]]:
    """Per varied variable: (FMI type, unit) for the table's column types."""
    from ..system import split_instance_name, unit_name

    kinds = {}
    for name in names:
        split = split_instance_name(name, system.components)
        var = system.components[split[0]].variables[split[1]] if split else None
        kinds[name] = (var.type, unit_name(var)) if var is not None else ("String", None)
    return kinds


def distribution_specs(distributions: Mapping[str, str] | Sequence[str] | None
                        ) -> list[str]:
    """``distributions`` as ``NAME=KIND(ARGS)`` texts."""
    if isinstance(distributions, Mapping):
        return [f"{n}={d}" for n, d in distributions.items()]
    return list(distributions or ())


def derive_texts(derive: Mapping[str, str] | Sequence[str] | str) -> list[str]:
    """``derive`` as ``NAME=TEMPLATE`` texts (one text alone is one derivation)."""
    if isinstance(derive, Mapping):
        return [f"{n}={t}" for n, t in derive.items()]
    if isinstance(derive, str):
        return [derive]
    return [str(d) for d in derive]


def case_labels(case_list: Sequence[Case], metrics: Sequence[Metric]) -> list[str]:
    """The case values' names (``T`` of ``--grid T=...``), none of them the name of a
    column the table has already."""
    labels = list(dict.fromkeys(n for c in case_list for n, _ in c.labels))
    for label in labels:
        if label in RESERVED or label in {m.name for m in metrics}:
            raise UsageError(f"case value '{label}': a column of the table already has "
                             "this name (choose another)")
    return labels


def recorded_variables(kept: Sequence[str] | None, needed: Sequence[str], keep_results: bool
              ) -> tuple[str, ...] | None:
    """The variables a case records: what ``--variables`` keeps and the metrics read;
    None (every output) without ``--variables`` unless only the metrics need any."""
    if kept is not None:
        return tuple(dict.fromkeys([*kept, *needed]))
    if needed and not keep_results:  # only what the metrics read is recorded
        return tuple(needed)
    return None
