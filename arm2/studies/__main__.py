"""``python -m arm2.studies {motion-time,robustness,all}``: run the studies, write
their pages and figures (default ``docs/studies/``); the sweeps' tables go to
``build/studies/`` and are resumed when run again."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from orchestrator.errors import OrchestratorError

from .cli import add_arguments, run


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m arm2.studies", description=__doc__)
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run(args)
    except OrchestratorError as err:
        print(f"arm2.studies: error: {err}", file=sys.stderr)
        return err.exit_code


if __name__ == "__main__":  # the guard dask's worker processes need
    raise SystemExit(main())
