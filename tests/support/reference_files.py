"""Compare a reference file that its script writes afresh with the committed one.

The reference scripts (``fmus/*/make_reference.py``) are deterministic: two runs in one
process write the same bytes, and the tests check that exactly. The committed files
were written with older numpy/scipy, and other versions round differently in the last
digits (``scipy.linalg.expm``, ``numpy.linalg.solve``, the matrix products), so a
regenerated file is compared with the committed one by number: the same header, the
same time column (exactly: measured equal), every other column within a bound relative
to the column's range, and in a sidecar (its ``.opt`` and its ``.setup.json``) the same
keys with the same text or numbers within the same bound.

``python -m tests.support.reference_files`` regenerates the files into a temporary folder and
prints, per file, the worst |fresh - committed| / range over its columns: the figures
of :data:`MEASURED`.
"""

from __future__ import annotations

import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from fmus.joint_motor import make_reference as motor_ref
from fmus.quintic_planner import make_reference as planner_ref
from fmus.sidecar import EPS, SETUP_SUFFIX, read_sidecar, setup_path

#: File -> worst |fresh - committed| / range of the column over its value columns,
#: measured with numpy 2.4.6 / scipy 1.17.1 against the committed files (the column in
#: the comment). The servo references are closed loops whose gains amplify the
#: round-off: moving every entry of their ``expm`` by one ulp changes U_applied by
#: 3.9e-11 (servo) and 4.1e-11 (governed) of its range.
MEASURED: dict[str, float] = {
    "QuinticPlanner_ref.csv": 2.91e-15,        # lateral.qd
    "QuinticPlanner_cubic_ref.csv": 0.0,
    "JointMotor_in.csv": 0.0,
    "JointMotor_rotation_ref.csv": 6.23e-15,   # i
    "JointMotor_stretch_ref.csv": 2.69e-15,    # i
    "JointMotor_lateral_ref.csv": 2.71e-15,    # i
    "JointMotor_vertical_ref.csv": 3.15e-15,   # i
    "JointMotor_servo_in.csv": 3.87e-15,       # qd_ref
    "JointMotor_servo_ref.csv": 9.74e-11,      # U_applied
    "JointMotor_governed_in.csv": 1.41e-15,    # q_ref
    "JointMotor_governed_ref.csv": 2.23e-12,   # U_applied
    # Written with these very versions (identical when regenerated).
    "JointMotor_friction_in.csv": 0.0,
    "JointMotor_friction_ref.csv": 0.0,
}
#: The sidecars (``.opt`` and ``.setup.json``) were measured identical (their numbers
#: are the scripts' tables and ``tolerance_for`` of them); a number may still move by
#: the rounding of its file.
SIDECAR_OF = {f"{name.removesuffix('.csv')}{suffix}": name for name in MEASURED
              if name.endswith("_ref.csv") for suffix in (".opt", SETUP_SUFFIX)}


def bound(name: str) -> float:
    """Largest |fresh - committed| / range allowed in the file ``name``: 10x the
    measured figure, at least 10 ulp (a file that matched to the last bit)."""
    return 10.0 * max(MEASURED[SIDECAR_OF.get(name, name)], EPS)


def _read_csv(path: Path) -> tuple[str, np.ndarray]:
    header, *rows = Path(path).read_text(encoding="ascii").splitlines()
    return header, np.array([[float(cell) for cell in row.split(",")] for row in rows])


def relative_deviations(fresh: np.ndarray, committed: np.ndarray) -> np.ndarray:
    """max |fresh - committed| over the rows of each column / the committed column's
    range (1 where the column is constant); both of shape (rows, columns)."""
    span = np.ptp(committed, axis=0)
    return np.max(np.abs(fresh - committed), axis=0) / np.where(span > 0.0, span, 1.0)


def assert_values_match(fresh: np.ndarray, committed: np.ndarray, columns: Sequence[str],
                        limit: float, what: str) -> None:
    """Every column of ``fresh`` within ``limit`` x its range of ``committed``."""
    assert fresh.shape == committed.shape, f"{what}: shape {fresh.shape} != {committed.shape}"
    deviations = relative_deviations(fresh, committed)
    bad = [f"{c}: {d:.3g}" for c, d in zip(columns, deviations, strict=True) if not d <= limit]
    assert not bad, f"{what}: |fresh - committed| / range > {limit:.3g} in " + ", ".join(bad)


def assert_same_csv(fresh: Path, committed: Path) -> None:
    """The regenerated CSV is the committed one up to the rounding of :func:`bound`."""
    fresh_header, fresh_rows = _read_csv(fresh)
    header, rows = _read_csv(committed)
    assert fresh_header == header, f"{fresh.name}: header {fresh_header!r} != {header!r}"
    assert fresh_rows.shape == rows.shape, f"{fresh.name}: {fresh_rows.shape} != {rows.shape}"
    assert np.array_equal(fresh_rows[:, 0], rows[:, 0]), f"{fresh.name}: time column"
    assert_values_match(fresh_rows[:, 1:], rows[:, 1:], header.split(",")[1:],
                        bound(fresh.name), fresh.name)


def assert_same_sidecar(fresh: Path, committed: Path) -> None:
    """The same keys in the same order; each value the same text, or the same count of
    numbers each within :func:`bound` of the committed one relative to its size."""
    new, old = read_sidecar(fresh), read_sidecar(committed)
    assert list(new) == list(old), f"{fresh.name}: keys differ"
    limit = bound(fresh.name)
    for key, value in old.items():
        if new[key] == value:
            continue
        ours, theirs = new[key].split(), value.split()
        try:
            close = len(ours) == len(theirs) and all(
                abs(float(a) - float(b)) <= limit * abs(float(b))
                for a, b in zip(ours, theirs, strict=True))
        except ValueError:
            close = False
        assert close, f"{fresh.name}: {key} is {new[key]!r}, committed {value!r}"


def assert_same_file(fresh: Path, committed: Path) -> None:
    """:func:`assert_same_csv` or :func:`assert_same_sidecar` by the file's suffix."""
    if fresh.suffix == ".csv":
        assert_same_csv(fresh, committed)
    elif fresh.name.endswith(SETUP_SUFFIX):  # read with its .opt, whose keys it adds
        assert_same_sidecar(fresh.with_name(fresh.name.removesuffix(SETUP_SUFFIX) + ".opt"),
                            committed.with_name(
                                committed.name.removesuffix(SETUP_SUFFIX) + ".opt"))
    else:
        assert fresh.suffix == ".opt", fresh.name
        assert_same_sidecar(fresh, committed)


def regenerate(dest: Path) -> list[tuple[Path, Path]]:
    """Run the planner and motor reference scripts into ``dest``; returns the pairs
    (written file, committed file), in a fixed order."""
    written = planner_ref.main(dest / "planner")
    written += [setup_path(path) for path in written if setup_path(path).is_file()]
    pairs = [(path, planner_ref.HERE / path.name) for path in written]
    motor_dest, here = dest / "joint_motor", motor_ref.HERE
    motor_dest.mkdir(parents=True)
    motor_ref.HERE = motor_dest  # the script writes beside itself
    try:
        motor_ref.main()
    finally:
        motor_ref.HERE = here
    return pairs + [(path, here / path.name) for path in sorted(motor_dest.glob("JointMotor_*"))]


def main() -> int:
    import scipy

    print(f"numpy {np.__version__}, scipy {scipy.__version__}")
    with tempfile.TemporaryDirectory(prefix="reference_files_") as tmp:
        for fresh, committed in regenerate(Path(tmp)):
            if fresh.read_bytes() == committed.read_bytes():
                print(f"{fresh.name:<32} identical")
            elif fresh.suffix == ".csv":
                header, rows = _read_csv(committed)
                fresh_rows = _read_csv(fresh)[1]
                deviations = relative_deviations(fresh_rows[:, 1:], rows[:, 1:])
                worst = int(np.argmax(deviations))
                time_shift = float(np.max(np.abs(fresh_rows[:, 0] - rows[:, 0])))
                print(f"{fresh.name:<32} worst {deviations[worst]:.3g} of the range"
                      f" ({header.split(',')[1:][worst]}), time {time_shift:.3g} s,"
                      f" bound {bound(fresh.name):.3g}")
            else:
                print(f"{fresh.name:<32} differs (see assert_same_sidecar)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
