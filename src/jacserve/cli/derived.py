"""The CLI subcommands of the declared analyses, derived from their declarations.

For each :class:`~jacserve.usecases.declarations.Analysis`, :func:`add_command` builds the
subcommand: MODEL with ``--xacro-arg`` and ``--package-path`` (the shared model options), then
one flag per declared parameter (``--q`` with ``--deg``, ``--frame``, …) with a help text that
states its default, then ``--json``. :func:`run_command` reads the flags back into the use
case's typed arguments (vectors parsed, joint angles and rates from degrees under ``--deg``),
runs it (:func:`~jacserve.usecases.declarations.call`: the result with its warnings) and gives
the result and its text (the declaration's, else the result's labelled table).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

from ..core.errors import InputError
from ..core.parsing import parse_vector
from ..usecases.declarations import Analysis, Kind, Param, call, words
from .arguments import MODEL_HELP, xacro_args
from .common import joint_positions, joint_rates, load_model

__all__ = ["CUSTOM", "add_command", "run_command"]

#: A CLI command that replaces the generic one for an analysis, by name (filled by cli/main.py).
CUSTOM: dict[str, Callable[[argparse.Namespace], tuple[Any, str]]] = {}


def _deg_help(analysis: Analysis) -> str:
    """``--deg``'s help: which of this command's flags it turns to degrees."""
    rates = [p.option for p in analysis.cli_params() if p.kind is Kind.JOINT_RATES]
    if not rates:
        return "angles in degrees: --q read and joint angles shown; JSON stays in rad"
    named = ", ".join(["--q", *rates])
    return (
        f"angles in degrees: {named} read (rates in deg/s, deg/s²) and joint angles shown; JSON stays in rad"
    )


def add_command(sub, analysis: Analysis) -> argparse.ArgumentParser:
    """Add the subcommand of ``analysis`` to the subparsers ``sub``; returns its parser."""
    summary = words(analysis.summary, "cli")
    p = sub.add_parser(analysis.name, help=summary, description=words(analysis.description, "cli") or None)
    p.add_argument("model", metavar="MODEL", help=MODEL_HELP)
    xacro_args(p)
    for param in analysis.cli_params():
        _add(p, param)
        if param.kind is Kind.JOINT_POSITIONS:
            p.add_argument("--deg", action="store_true", help=_deg_help(analysis))
    p.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")
    return p


def _add(p: argparse.ArgumentParser, param: Param) -> None:
    """One flag for ``param``."""
    kwargs: dict[str, Any] = {"help": param.described("cli"), "dest": param.name}
    if param.kind is Kind.FLAG:
        p.add_argument(param.option, action="store_true", **kwargs)
        return
    if param.kind is Kind.CHOICE:
        kwargs["choices"] = list(param.choices)
    elif param.kind is Kind.NUMBER:
        kwargs["type"] = float
    elif param.kind is Kind.INTEGER:
        kwargs["type"] = int
    if param.const is not None:
        kwargs.update(nargs="?", const=param.const)
    if param.metavar:
        kwargs["metavar"] = param.metavar
    p.add_argument(param.option, default=param.default, required=param.required, **kwargs)


def _in_bounds(param: Param, value: float) -> float:
    """``value`` if within the parameter's bounds; an :class:`InputError` naming them otherwise."""
    low_ok = param.low is None or (value > param.low if param.low_open else value >= param.low)
    if low_ok and (param.high is None or value <= param.high):
        return value
    low = "" if param.low is None else f"{'>' if param.low_open else '>='} {param.low:g}"
    high = "" if param.high is None else f"<= {param.high:g}"
    bounds = " and ".join(b for b in (low, high) if b)
    raise InputError(f"{value:g} is out of range; it must be {bounds}", field=param.name)


def _value(param: Param, args: argparse.Namespace, robot) -> Any:
    """The use case's argument from the flag's text (``None`` when not given)."""
    text = getattr(args, param.name, None)
    if text is None or param.kind in (Kind.FLAG, Kind.CHOICE, Kind.FRAME, Kind.ROWS, Kind.TEXT):
        return text
    if param.kind in (Kind.NUMBER, Kind.INTEGER):
        return _in_bounds(param, text)
    if param.words and text.strip().lower() in param.words:
        return text.strip().lower()
    if param.kind is Kind.JOINT_RATES:
        return joint_rates(args, robot, text, param.option, param.name)
    return parse_vector(text, param.option, param.length)


def run_command(analysis: Analysis, args: argparse.Namespace) -> tuple[Any, str]:
    """Run the subcommand of ``analysis``: ``(result, text)``."""
    custom = CUSTOM.get(analysis.name)
    if custom is not None:  # its own command, with the declared bounds checked first
        for param in analysis.cli_params():
            value = getattr(args, param.name, None)
            if value is not None and param.kind in (Kind.NUMBER, Kind.INTEGER):
                _in_bounds(param, value)
        return custom(args)
    robot = load_model(args)
    q = joint_positions(args, robot)
    values = {p.name: _value(p, args, robot) for p in analysis.cli_params()[1:]}
    result = call(analysis, robot, q, values)
    text = analysis.text(result, robot, args) if analysis.text is not None else str(result)
    return result, text
