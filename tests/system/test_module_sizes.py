"""Modules a reader can take in: no module of the product's Python code (the master
``orchestrator/``, the plugin ``arm2/``, the tools ``tools/``, the FMUs ``fmus/``) is
longer than :data:`MAX_LINES`. ruff's C901 bounds each function (``pyproject.toml``);
this bounds each file, so a module that grows past it is split by concept, not left to
grow. The exceptions are named in :data:`EXCEPTIONS` with their reason; the benchmark
drivers (run on demand) are outside the rule."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
MAX_LINES = 700
CHECKED = ("orchestrator", "arm2", "tools", "fmus")
#: Modules allowed past the bound, and why.
EXCEPTIONS = {
    "fmus/joint_motor/joint_motor_model.py":
        "the drive's 1-kHz sample loop written out in one function for speed, with the "
        "stepping paths it shares its locals with (friction, voltage mode)",
}


def module_lengths(root: Path, folders: tuple[str, ...]) -> dict[str, int]:
    """Lines of every ``*.py`` under ``folders`` of ``root``, by relative path."""
    return {str(path.relative_to(root)): len(path.read_text(encoding="utf-8").splitlines())
            for folder in folders for path in sorted((root / folder).rglob("*.py"))}


def test_no_module_is_longer_than_the_bound() -> None:
    lengths = module_lengths(REPO, CHECKED)
    assert len(lengths) > 60  # the walk found the package, not an empty folder
    too_long = {path: lines for path, lines in lengths.items()
                if lines > MAX_LINES and path not in EXCEPTIONS}
    assert not too_long, f"split by concept (at most {MAX_LINES} lines): {too_long}"
    # an exception that no longer needs it is taken off the list
    assert all(lengths[path] > MAX_LINES for path in EXCEPTIONS), EXCEPTIONS


def test_the_bound_catches_a_long_module(tmp_path: Path) -> None:
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "long.py").write_text("x = 1\n" * (MAX_LINES + 1))
    (tmp_path / "pkg" / "short.py").write_text("x = 1\n" * MAX_LINES)
    lengths = module_lengths(tmp_path, ("pkg",))
    assert lengths == {"pkg/long.py": MAX_LINES + 1, "pkg/short.py": MAX_LINES}
