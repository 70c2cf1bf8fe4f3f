"""``python -m jacserve.service``: the service on its own (``jacserve serve`` runs the same)."""

from __future__ import annotations

import argparse

from .server import add_arguments, run

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Parse the ``serve`` options and serve."""
    parser = argparse.ArgumentParser(
        prog="python -m jacserve.service", description="Run the jacserve HTTP service."
    )
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
