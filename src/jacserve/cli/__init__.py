"""The ``jacserve`` command line: parse, call the analysis layer, present (:mod:`.main`)."""

from __future__ import annotations

from .main import get_argument_parser, main, parse_vector

__all__ = ["get_argument_parser", "main", "parse_vector"]
