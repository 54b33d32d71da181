"""Modules a reader can take in: no module of the product's Python code (the master
``orchestrator/``, the plugin ``arm2/``, the tools ``tools/``) is longer than
:data:`MAX_LINES`. ruff's C901 bounds each function (``pyproject.toml``); this bounds
each file, so a module that grows past it is split by concept, not left to grow. The
FMUs (``fmus/``, each a self-contained model whose hot loops are written out on
purpose) and the benchmark drivers are outside this rule."""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
MAX_LINES = 700
CHECKED = ("orchestrator", "arm2", "tools")


def module_lengths(root: Path, folders: tuple[str, ...]) -> dict[str, int]:
    """Lines of every ``*.py`` under ``folders`` of ``root``, by relative path."""
    return {str(path.relative_to(root)): len(path.read_text(encoding="utf-8").splitlines())
            for folder in folders for path in sorted((root / folder).rglob("*.py"))}


def test_no_module_is_longer_than_the_bound() -> None:
    lengths = module_lengths(REPO, CHECKED)
    assert len(lengths) > 60  # the walk found the package, not an empty folder
    too_long = {path: lines for path, lines in lengths.items() if lines > MAX_LINES}
    assert not too_long, f"split by concept (at most {MAX_LINES} lines): {too_long}"


def test_the_bound_catches_a_long_module(tmp_path: Path) -> None:
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "long.py").write_text("x = 1\n" * (MAX_LINES + 1))
    (tmp_path / "pkg" / "short.py").write_text("x = 1\n" * MAX_LINES)
    lengths = module_lengths(tmp_path, ("pkg",))
    assert lengths == {"pkg/long.py": MAX_LINES + 1, "pkg/short.py": MAX_LINES}
