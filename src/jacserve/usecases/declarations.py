"""One declaration per analysis: the front ends (CLI, HTTP, worker, warm-up) are derived from it.

An :class:`Analysis` says, once, everything a front end needs of an analysis at one configuration:

* ``name``: the CLI subcommand and the URL's last segment (``POST /v1/models/{id}/<name>``);
* ``params``: the typed request, one :class:`Param` per argument (its JSON field and Python
  keyword, its :class:`Kind` of value with units, default, help text and CLI spelling); the parts
  every analysis shares (``q`` with ``--deg``, ``frame``, ``rows``, ``expressed_in``, ``point``)
  are declared once below and reused; MODEL (with ``--xacro-arg`` and ``--package-path``) and
  ``--json`` are added by every front end to every analysis;
* ``run``: the use case, ``run(robot, q, **params) -> result`` (:mod:`jacserve.usecases.commands`);
* ``results``: the result types it answers (:mod:`jacserve.core.results`: their ``to_dict()`` is
  the JSON, their table ``print(result)``, the service's response schema generated from them);
* ``text``: the terminal text of the CLI (:mod:`jacserve.present.texts`; default: the result's
  labelled table).

From these, :mod:`jacserve.cli.derived` builds each subcommand with its flags and help (stating
the real defaults), :mod:`jacserve.service.routers.analyses` and :mod:`jacserve.service.schemas`
each route with its request and response schemas (hence the OpenAPI), and
:mod:`jacserve.service.analyses` the worker's dispatch table and warm-up; :func:`call` runs an
analysis and gives its result the ``warnings`` every result carries.

The built-in analyses are declared in :mod:`jacserve.usecases.catalog`. A package adds one with
an entry point in the group ``jacserve.analyses`` naming a module that calls :func:`register`
(or an :class:`Analysis` object); :func:`jacserve.usecases.catalog.analyses` loads them, so the
CLI, the service's workers and its routes all see it.
"""

from __future__ import annotations

import enum
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from typing import Any

__all__ = [
    "ENTRY_POINT_GROUP",
    "EXPRESSED_IN",
    "FRAME",
    "POINT",
    "ROWS",
    "Analysis",
    "Kind",
    "Param",
    "Q",
    "call",
    "register",
    "registered",
    "unregister",
    "words",
]

#: The entry-point group of analyses declared by other packages.
ENTRY_POINT_GROUP = "jacserve.analyses"


class Kind(enum.Enum):
    """What a parameter's value is: its units, how the CLI reads it and which JSON type it takes."""

    #: Joint positions [rad | m], one per joint, the model's joint order; angles in deg under --deg.
    JOINT_POSITIONS = "joint positions"
    #: Joint rates or accelerations [rad/s | m/s, rad/s² | m/s²], one per joint; deg under --deg.
    JOINT_RATES = "joint rates"
    #: Joint torques and forces [N·m | N], one per joint.
    JOINT_EFFORTS = "joint efforts"
    #: A task-space vector of up to six values, one per selected row (a twist, an acceleration).
    TASK_VECTOR = "task vector"
    #: A wrench: six values [N, N·m].
    WRENCH = "wrench"
    #: A point or a vector of three coordinates [m, or the unit the help states].
    VECTOR3 = "vector3"
    #: A frame name of the model (links and fixed-joint frames).
    FRAME = "frame"
    #: Task rows: labels such as ``vx,vy`` or a group (all, linear, angular, planar).
    ROWS = "rows"
    #: One of ``choices``.
    CHOICE = "choice"
    #: On or off.
    FLAG = "flag"
    #: A real number within ``low`` (``low_open``: excluded) and ``high``.
    NUMBER = "number"
    #: A whole number within ``low`` and ``high``.
    INTEGER = "integer"
    #: Free text that the analysis reads itself (a file name, a pair of joint names).
    TEXT = "text"


#: Kinds whose value is one vector per configuration in a batch (or one vector for all of them).
PER_CONFIGURATION = frozenset({Kind.JOINT_RATES, Kind.JOINT_EFFORTS, Kind.TASK_VECTOR, Kind.WRENCH})


@dataclass(frozen=True)
class Param:
    """One argument of an analysis, as the Python API, the CLI and the JSON request name it.

    Attributes:
        name: the Python keyword and JSON field (``expressed_in``); the CLI flag is ``flag``.
        kind: what the value is (:class:`Kind`), with its units.
        help: one line: what it is, its units; the CLI adds ``(default: …)`` from ``default``.
        default: its value when not given (``None``: the analysis decides, as ``help`` says).
        required: whether the request must give it.
        choices: the valid values of a :attr:`Kind.CHOICE`.
        words: words a vector may be instead (``secondary``: ``manipulability``).
        length: the number of values of a vector, when fixed.
        low, high: the bounds of a number; ``low_open`` excludes ``low`` itself.
        flag: the CLI spelling (default ``--`` and the name with dashes).
        metavar: the CLI placeholder of the value.
        cli, http: whether the CLI and the HTTP request take it.
        default_text: how the help states a default that ``default`` cannot (``from σ_min``).
        const: the CLI value of the flag given without one (``--scan`` alone: 2000).
        argument: whether it is an argument of the use case (``False``: the CLI command reads it).
    """

    name: str
    kind: Kind
    help: str
    default: Any = None
    required: bool = False
    choices: tuple[str, ...] = ()
    words: tuple[str, ...] = ()
    length: int | None = None
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    flag: str | None = None
    metavar: str | None = None
    cli: bool = True
    http: bool = True
    default_text: str | None = None
    const: Any = None
    argument: bool = True

    @property
    def option(self) -> str:
        """The CLI flag (``--expressed-in``)."""
        return self.flag or "--" + self.name.replace("_", "-")

    def described(self, front: str = "cli") -> str:
        """The help as front end ``front`` (``cli`` or ``http``) says it, with its real default stated.

        ``{name}`` in a help text names another parameter: ``--name`` on the CLI, ``'name'`` over
        HTTP; each front end adds what only it needs to say (the CLI: how a vector is written and
        ``--deg``; HTTP: what a batch is).
        """
        text = words(self.help, front) + _FRONT_NOTES.get((self.kind, front), "")
        if "default" in self.help:
            return text
        if self.default_text is not None:
            default = words(self.default_text, front)
        elif self.kind is Kind.FLAG or self.default is None:
            return text
        else:
            default = str(self.default)
        return f"{text} (default: {default})"

    @property
    def per_configuration(self) -> bool:
        """Whether a batch may give one value per configuration (``q`` defines the batch)."""
        return self.kind in PER_CONFIGURATION or self.kind is Kind.JOINT_POSITIONS

    def but(self, **changes: Any) -> Param:
        """A copy with some attributes changed (a shared part adapted to one analysis)."""
        return replace(self, **changes)


#: ``{name}``: a parameter, named as each front end spells it; ``{{n}}``: the literal ``{n}`` (a frame).
_NAMED = re.compile(r"\{\{([^{}]*)\}\}|\{([a-z_]+)\}")

#: What each front end adds to a kind of parameter's help.
_FRONT_NOTES = {
    (Kind.JOINT_POSITIONS, "cli"): "; 0.3,0.9 or (0.3, 0.9) or [0.3,0.9], pi/2 allowed; degrees with --deg",
    (Kind.JOINT_RATES, "cli"): "; comma-separated, in degrees with --deg",
    (Kind.JOINT_POSITIONS, "http"): "; a list of lists is a batch",
    (Kind.JOINT_RATES, "http"): "; in a batch, one vector for all configurations or one per configuration",
    (Kind.JOINT_EFFORTS, "http"): "; in a batch, one vector for all configurations or one per configuration",
    (Kind.TASK_VECTOR, "http"): "; in a batch, one vector for all configurations or one per configuration",
    (Kind.WRENCH, "http"): "; in a batch, one wrench for all configurations or one per configuration",
}


def words(text: str, front: str) -> str:
    """``text`` with each ``{name}`` as front end ``front`` names the parameter: ``--name`` or ``'name'``.

    A doubled ``{{n}}`` is the frame ``{n}`` itself, written as such by both front ends.
    """

    def named(m: re.Match) -> str:
        if m.group(1) is not None:
            return "{" + m.group(1) + "}"
        return "--" + m.group(2).replace("_", "-") if front == "cli" else f"'{m.group(2)}'"

    return _NAMED.sub(named, text)


# ---------------------------------------------------------------------------------------- shared parts
#: The configuration: every analysis at one q takes it first.
Q = Param(
    "q",
    Kind.JOINT_POSITIONS,
    "joint positions [rad | m], one per joint in the model's joint order",
    default_text="neutral, i.e. zero, or the midpoint of limits that exclude zero",
)
#: The end-effector frame {n}.
FRAME = Param(
    "frame",
    Kind.FRAME,
    "end-effector frame {{n}} (case-insensitive)",
    default_text="the model's default frame, its tip",
)
#: The task rows.
ROWS = Param(
    "rows",
    Kind.ROWS,
    "task rows, e.g. vx,vy (or all, linear, angular, planar = vx,vy,wz)",
    default_text="the model's default rows: vx,vy for the bundled planar arms, all six otherwise",
)
#: The frame {k} whose axes the rows use.
EXPRESSED_IN = Param(
    "expressed_in",
    Kind.FRAME,
    "conventional form only: the frame whose axes the rows use (Craig's ^kJ)",
    default_text="the base {0}",
)
#: A point fixed on the frame.
POINT = Param(
    "point",
    Kind.VECTOR3,
    "a point fixed on the frame, x,y,z [m] in its coordinates: the result is the point's",
    metavar="X,Y,Z",
    default_text="the frame origin",
)


@dataclass(frozen=True, eq=False)  # compared and hashed by identity: one object per declaration
class Analysis:
    """The declaration of one analysis at one configuration (see the module docstring).

    Attributes:
        name: the CLI subcommand and the URL's last segment.
        summary: one line: the CLI's help and the OpenAPI summary (``{name}`` names a parameter).
        run: the use case, ``run(robot, q, **params)`` -> a result of ``results``.
        params: its request, ``q`` first.
        results: the result types it answers (the first is the main one).
        description: a longer description (the route's docstring, the CLI's description).
        text: the CLI's terminal text, ``text(result, robot, options)`` (options: the CLI's
            parsed arguments; ``options.deg``); ``None``: ``str(result)``, its labelled table.
        validate: a check of the whole request before it runs (``validate(params)``, raising
            :class:`~jacserve.core.errors.InputError`): the rules that tie parameters together.
        cost_exponent: how its cost grows with the number of joints n (1: linear, 3: an SVD):
            the service's heavy lane weighs a request by ``configurations · n^cost_exponent``.
        warm_up: requests that run it on the service's two-joint warm-up arm, each once (``q``
            defaults to a batch of two configurations); every path a request may take should be
            warmed, so that no task imports a module later.
        batch: a whole-batch path for the service, ``batch(robot, params) -> documents or None``
            (``None``: one configuration at a time).
        table: the result's labelled table (``table(result) -> Table``), registered for ``print``
            when the result type has none of its own.
    """

    name: str
    summary: str
    run: Callable[..., Any]
    params: tuple[Param, ...]
    results: tuple[type, ...]
    description: str = ""
    text: Callable[..., str] | None = None
    validate: Callable[[Mapping[str, Any]], None] | None = None
    cost_exponent: int = 1
    warm_up: tuple[Mapping[str, Any], ...] = ()
    batch: Callable[..., Any] | None = None
    table: Callable[..., Any] | None = None

    def param(self, name: str) -> Param:
        """The parameter ``name``."""
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)

    def http_params(self) -> tuple[Param, ...]:
        """The parameters a JSON request takes."""
        return tuple(p for p in self.params if p.http)

    def cli_params(self) -> tuple[Param, ...]:
        """The parameters the CLI takes."""
        return tuple(p for p in self.params if p.cli)


#: Every declared analysis by name, in declaration order (:func:`register` adds to it).
_REGISTRY: dict[str, Analysis] = {}


def register(analysis: Analysis) -> Analysis:
    """Add ``analysis`` to the declared analyses (a name already declared is replaced); returns it."""
    if not isinstance(analysis, Analysis):
        raise TypeError(f"register() takes an Analysis, got {type(analysis).__name__}")
    if not analysis.params or analysis.params[0].name != "q":
        raise ValueError(f"analysis {analysis.name!r}: its first parameter must be q")
    if analysis.table is not None:
        from ..core.tables import register_table

        for cls in analysis.results:
            register_table(cls, analysis.table)
    _REGISTRY[analysis.name] = analysis
    return analysis


def unregister(name: str) -> Analysis | None:
    """Remove the analysis ``name`` (a plug-in's, in a test); returns it, or ``None`` if none was."""
    return _REGISTRY.pop(name, None)


def registered() -> dict[str, Analysis]:
    """The analyses registered so far (:func:`jacserve.usecases.catalog.analyses` loads them all)."""
    return dict(_REGISTRY)


def call(analysis: Analysis, robot, q, params: Mapping[str, Any]):
    """Run ``analysis`` on ``robot`` at ``q`` with ``params`` (the request's, by name), with warnings.

    Parameters left out (or ``None``) take the use case's defaults. The result gets the warnings
    every result carries (:func:`jacserve.analysis.result_warnings.annotate`: q outside the joint
    limits, near a singularity, damping applied), whatever analysis made it.
    """
    from ..analysis import result_warnings

    if analysis.validate is not None:
        analysis.validate(params)
    given = {
        p.name: params[p.name] for p in analysis.params[1:] if p.argument and params.get(p.name) is not None
    }
    return result_warnings.annotate(robot, analysis.run(robot, q, **given))
