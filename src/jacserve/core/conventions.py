r"""The notation of jacserve, written down once (the project's CONVENTIONS, in code).

Frames and symbols
    ``{0}`` is the model's base: the URDF root link, Pinocchio's ``universe`` (fixed base).
    ``{n}`` is the chosen end-effector frame: any URDF link or fixed-joint frame.
    ``T_a_b = (R_a_b, p_a_b)`` is the pose of frame b in frame a; it maps b-coordinates to
    a-coordinates. Pinocchio's ``data.oMf[i]`` is ``T_0_frame``. Variables are named that way:
    ``R_0_n``, ``p_0_n``; Jacobians ``J_<expressed-in>_<form>`` (``J_0_conv``, ``J_n_body``).
    ``z_i`` is joint i's unit axis and ``o_i`` its joint-frame origin, both in {0} at the current q.
    ``[p]x`` is the skew matrix with ``[p]x w = p x w``.

Twists (velocity 6-vectors) — rows are index ranges
    conventional  ``[v_n; w_n]``: rows 0:3 linear velocity of the origin of {n}, rows 3:6
                  angular velocity; expressed in {0} (or any frame {k} on request, Craig's ``^kJ``).
                  Pinocchio ``LOCAL_WORLD_ALIGNED`` (``^nJ`` is ``LOCAL``).
    screw         ``[w_n; v_o]``: rows 0:3 angular velocity, rows 3:6 linear velocity of the point
                  of the end-effector body that coincides with the origin of {0}; expressed in {0}.
                  Pinocchio ``WORLD`` with its two 3-row blocks swapped.
    body          ``[w_b; v_b]``: rows 0:3 angular, rows 3:6 linear velocity of the origin of {n};
                  expressed in {n}. Pinocchio ``LOCAL`` with its blocks swapped.
    ``v_o = v_n - w_n x p_0_n``, so ``J_screw = [[0, I], [I, [p_0_n]x]] J_conv``.

Jacobian columns (conventional, fixed base)
    revolute / continuous ``[z_i x (p_0_n - o_i); z_i]``, prismatic ``[z_i; 0]``; fixed joints give
    no column. Screw columns: revolute ``[z_i; o_i x z_i]``, prismatic ``[0; z_i]``.

Wrenches (static force 6-vectors)
    conventional  ``F = [f; n]``: force the end effector exerts on its environment, then the moment
                  about the origin of {n}; both in {0}. ``tau = J_conv^T F`` (gravity excluded).
    screw         ``[m_o; f]``: moment about the origin of {0}, then force; ``tau = J_screw^T [m_o; f]``.
    Power is ``twist^T wrench`` in matching orderings.

Units: SI throughout — m, rad, m/s, rad/s, N, N·m. Every 6-vector or 6×n result carries its
row labels, reference point and expressed-in frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import Enum

from .errors import InputError

__all__ = [
    "ANALYTICAL",
    "ANGULAR_FIRST",
    "FORMS",
    "JACOBIAN_FORMS",
    "LINEAR_FIRST",
    "PAIRINGS",
    "ROW_GROUPS",
    "WRENCH_ANGULAR_FIRST",
    "WRENCH_LINEAR_FIRST",
    "Form",
    "Order",
    "natural_frame",
    "parse_form",
    "parse_jacobian_form",
    "parse_order",
    "parse_pairing",
    "reference_point",
    "row_labels",
    "select_rows",
    "wrench_labels",
]

#: Linear-first twist labels: rows 0:3 linear velocity [m/s], rows 3:6 angular velocity [rad/s].
LINEAR_FIRST: tuple[str, ...] = ("vx", "vy", "vz", "wx", "wy", "wz")
#: Angular-first twist labels: rows 0:3 angular velocity [rad/s], rows 3:6 linear velocity [m/s].
ANGULAR_FIRST: tuple[str, ...] = ("wx", "wy", "wz", "vx", "vy", "vz")
#: Force-first wrench labels: rows 0:3 force [N], rows 3:6 moment [N·m] (pairs with LINEAR_FIRST).
WRENCH_LINEAR_FIRST: tuple[str, ...] = ("fx", "fy", "fz", "nx", "ny", "nz")
#: Moment-first wrench labels: rows 0:3 moment [N·m], rows 3:6 force [N] (pairs with ANGULAR_FIRST).
WRENCH_ANGULAR_FIRST: tuple[str, ...] = ("nx", "ny", "nz", "fx", "fy", "fz")

#: Named groups accepted wherever task rows are chosen.
ROW_GROUPS: dict[str, tuple[str, ...]] = {
    "all": LINEAR_FIRST,
    "linear": ("vx", "vy", "vz"),
    "angular": ("wx", "wy", "wz"),
    "planar": ("vx", "vy", "wz"),
}


class Form(str, Enum):
    """The three Jacobian forms of docs/conventions.md."""

    CONVENTIONAL = "conventional"
    SCREW = "screw"
    BODY = "body"


class Order(str, Enum):
    """Ordering of a 6-vector: linear (force) first, or angular (moment) first."""

    LINEAR_FIRST = "linear-first"
    ANGULAR_FIRST = "angular-first"


_FORM_ORDER = {
    Form.CONVENTIONAL: Order.LINEAR_FIRST,
    Form.SCREW: Order.ANGULAR_FIRST,
    Form.BODY: Order.ANGULAR_FIRST,
}


#: The analytical form: the conventional form's linear rows, then the rates of an orientation
#: representation (:mod:`jacserve.kinematics.analytical`); a Jacobian and J̇ take it, a twist does not.
ANALYTICAL = "analytical"
#: The forms of a twist, a velocity and an inverse velocity.
FORMS = tuple(f.value for f in Form)
#: The forms a Jacobian and J̇ take.
JACOBIAN_FORMS = (*FORMS, ANALYTICAL)
#: The wrench orderings statics pairs with: conventional ``[f; n]`` and screw ``[m_o; f]``.
PAIRINGS = (Form.CONVENTIONAL.value, Form.SCREW.value)


def parse_form(form: str | Form) -> Form:
    """Return the :class:`Form` named by ``form``; raise :class:`InputError` listing the valid ones."""
    try:
        return Form(form)
    except ValueError:
        raise InputError(f"unknown form {form!r}; valid forms: {', '.join(FORMS)}", field="form") from None


def parse_jacobian_form(form: str | Form) -> Form | str:
    """The form of a Jacobian or J̇ request: a :class:`Form`, or :data:`ANALYTICAL`.

    Raises:
        InputError: any other form, listing :data:`JACOBIAN_FORMS`.
    """
    if form == ANALYTICAL:
        return ANALYTICAL
    try:
        return Form(form)
    except ValueError:
        valid = ", ".join(JACOBIAN_FORMS)
        raise InputError(f"unknown form {form!r}; valid forms: {valid}", field="form") from None


def parse_pairing(pairing: str | Form) -> Form:
    """The wrench ordering named by ``pairing`` (:data:`PAIRINGS`); :class:`InputError` listing them."""
    if pairing in PAIRINGS or pairing in (Form.CONVENTIONAL, Form.SCREW):
        return Form(pairing)
    valid = ", ".join(PAIRINGS)
    raise InputError(
        f"unknown pairing {pairing!r}; valid pairings: {valid} (conventional [f; n], screw [m_o; f])",
        field="pairing",
    )


def parse_order(order: str | Order) -> Order:
    """Return the :class:`Order` named by ``order``; raise :class:`InputError` listing the valid ones."""
    try:
        return Order(order)
    except ValueError:
        valid = ", ".join(o.value for o in Order)
        raise InputError(f"unknown order {order!r}; valid orders: {valid}") from None


def row_labels(form: Form) -> tuple[str, ...]:
    """Row labels of the full 6-row twist in ``form``."""
    return LINEAR_FIRST if _FORM_ORDER[form] is Order.LINEAR_FIRST else ANGULAR_FIRST


def wrench_labels(form: Form) -> tuple[str, ...]:
    """Component labels of the wrench that pairs with ``form`` (power = twist · wrench)."""
    return WRENCH_LINEAR_FIRST if _FORM_ORDER[form] is Order.LINEAR_FIRST else WRENCH_ANGULAR_FIRST


def select_rows(rows: str | Sequence[str] | None, form: Form) -> tuple[tuple[int, ...], tuple[str, ...]]:
    """Resolve a task-row selection into indices of the form's 6 rows and their labels.

    Args:
        rows: ``None`` (all six), a comma-separated string such as ``"vx,vy"``, a group name
            (``all``, ``linear``, ``angular``, ``planar``) or a sequence of labels. A label names a
            component of the form's own vector whatever its ordering (``vx``: the x component of
            the form's linear velocity, of the form's reference point, along its expressed-in
            axes); the selected rows keep the order given.
        form: the Jacobian form the rows index into.

    Returns:
        ``(indices, labels)`` with indices into the form's 6-row matrix.
    """
    labels = row_labels(form)
    if rows is None:
        return tuple(range(6)), labels
    if isinstance(rows, str):
        wanted: list[str] = []
        for token in rows.split(","):
            token = token.strip().lower()
            if not token:
                continue
            wanted.extend(ROW_GROUPS.get(token, (token,)))
    else:
        wanted = [str(r).strip().lower() for r in rows]
    if not wanted:
        raise InputError(f"no task rows selected; valid rows: {', '.join(LINEAR_FIRST)}", field="rows")
    unknown = [r for r in wanted if r not in labels]
    if unknown:
        groups = ", ".join(ROW_GROUPS)
        raise InputError(
            f"unknown task row {unknown[0]!r}; valid rows: {', '.join(LINEAR_FIRST)} (or {groups})",
            field="rows",
        )
    if len(set(wanted)) != len(wanted):
        raise InputError(f"task row repeated in {','.join(wanted)}; name each row once", field="rows")
    idx = tuple(labels.index(r) for r in wanted)
    return idx, tuple(wanted)


def reference_point(form: Form, frame: str, base: str) -> str:
    """Plain-words reference point of the linear rows of a twist in ``form``."""
    if form is Form.SCREW:
        return f"point of the {frame} body coincident with the origin of {base}"
    return f"origin of {frame}"


def natural_frame(form: Form, frame: str, base: str, expressed_in: str | None) -> str:
    """The frame whose axes the rows of ``form`` use; only the conventional form accepts another one.

    Conventional: ``expressed_in`` (default the base {0}); screw: {0}; body: {n} (``frame``).
    """
    if form is Form.CONVENTIONAL:
        return base if expressed_in is None else expressed_in
    natural = base if form is Form.SCREW else frame
    if expressed_in is not None and expressed_in != natural:
        raise InputError(
            f"the {form.value} form is expressed in {natural!r} by definition; --expressed-in "
            f"applies to the conventional form only"
        )
    return natural
