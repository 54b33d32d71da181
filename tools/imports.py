"""The import structure of a package: its modules, the arrows between them and the
floors they stand on.

An arrow A -> B means module A imports module B (``from .b import x``, ``from . import
b``, ``import pkg.b``), at the top of A or inside one of its functions (a deferred
import is still a dependency). The floor of a module is 0 when it imports nothing of
the package and otherwise one more than the highest floor it imports from at its top;
deferred imports are left out of the floors (they may point upward, which is what
they are for). A cycle among top-level imports is reported, not floored.

Usage::

    python tools/imports.py [ROOT]            # default: orchestrator, from the repo root
    python tools/imports.py orchestrator --json
    python tools/imports.py orchestrator --upward   # deferred imports that point up
"""

from __future__ import annotations

import argparse
import ast
import json
import sys
from pathlib import Path


def module_name(path: Path, root: Path) -> str:
    """``orchestrator/check/compare.py`` -> ``orchestrator.check.compare``."""
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(current: str, is_package: bool, level: int, target: str | None) -> str:
    """The absolute module of a relative import in ``current``."""
    base = current.split(".")
    if not is_package:
        base = base[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join([*base, *([target] if target else [])])


def imports_of(path: Path, root: Path, modules: set[str]) -> tuple[set[str], set[str]]:
    """(top-level, deferred) package modules that ``path`` imports."""
    name = module_name(path, root)
    tree = ast.parse(path.read_text(encoding="utf-8"))
    top: set[str] = set()
    deferred: set[str] = set()
    top_nodes = {id(node) for node in tree.body}
    # Imports under ``if TYPE_CHECKING:`` at the top are for annotations only.
    typing_only = {id(n) for node in tree.body if isinstance(node, ast.If)
                   and "TYPE_CHECKING" in ast.unparse(node.test) for n in ast.walk(node)}
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        found: list[str] = []
        if isinstance(node, ast.ImportFrom):
            base = (_resolve(name, path.name == "__init__.py", node.level, node.module)
                    if node.level else node.module or "")
            for alias in node.names:
                candidate = f"{base}.{alias.name}"
                found.append(candidate if candidate in modules else base)
        elif isinstance(node, ast.Import):
            found = [alias.name for alias in node.names]
        targets = {m for m in found if m in modules and m != name}
        # A package's __init__ is not imported by its own modules' relative imports.
        (top if id(node) in top_nodes else deferred).update(targets)
    return top, deferred - top


def structure(root: Path) -> dict[str, object]:
    """Modules, arrows, floors and cycles of the package at ``root``."""
    files = sorted(root.rglob("*.py"))
    modules = {module_name(path, root) for path in files}
    top: dict[str, set[str]] = {}
    deferred: dict[str, set[str]] = {}
    for path in files:
        name = module_name(path, root)
        top[name], deferred[name] = imports_of(path, root, modules)
    floors: dict[str, int] = {}
    cycles: list[list[str]] = []

    def floor(name: str, trail: tuple[str, ...]) -> int:
        if name in floors:
            return floors[name]
        if name in trail:
            cycles.append([*trail[trail.index(name):], name])
            return 0
        value = 1 + max((floor(dep, (*trail, name)) for dep in top[name]), default=-1)
        floors[name] = value
        return value

    for name in sorted(modules):
        floor(name, ())
    upward = sorted((a, b) for a, deps in deferred.items() for b in deps
                    if floors.get(b, 0) >= floors.get(a, 0))
    return {
        "modules": len(modules),
        "arrows": sum(len(top[m] | deferred[m]) for m in modules),
        "top_arrows": sum(len(top[m]) for m in modules),
        "floors": 1 + max(floors.values(), default=-1),
        "by_floor": {str(f): sorted(m for m, v in floors.items() if v == f)
                     for f in sorted(set(floors.values()))},
        "cycles": cycles,
        "upward_deferred": upward,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("root", nargs="?", default="orchestrator", type=Path)
    parser.add_argument("--json", action="store_true", help="the whole structure as JSON")
    parser.add_argument("--upward", action="store_true",
                        help="list the deferred imports that point to the same floor or up")
    args = parser.parse_args(argv)
    if not (args.root / "__init__.py").is_file():
        print(f"imports: {args.root} is not a package (no __init__.py)", file=sys.stderr)
        return 2
    found = structure(args.root.resolve())
    if args.json:
        print(json.dumps(found, indent=1))
        return 0
    print(f"{found['modules']} modules, {found['arrows']} arrows "
          f"({found['top_arrows']} at module level), {found['floors']} floors, "
          f"{len(found['cycles'])} cycle(s)")
    for level, names in found["by_floor"].items():  # type: ignore[union-attr]
        print(f"  floor {level}: {', '.join(n.split('.', 1)[-1] for n in names)}")
    if args.upward:
        for a, b in found["upward_deferred"]:  # type: ignore[union-attr]
            print(f"  deferred upward: {a} -> {b}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
