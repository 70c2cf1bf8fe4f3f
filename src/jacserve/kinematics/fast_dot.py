r"""The batched second order: ``J̇`` ``(N, m, n)`` and accelerations ``(N, m)`` of N configurations at once.

For configurations ``Q`` ``(N, n)`` [rad or m] and joint rates ``Qdot`` ``(N, n)`` [rad/s or m/s]:

* :func:`jacobians_dot`: ``J̇ = d/dt J_form(q + t q̇)`` at t = 0 of each pair, in the conventional
  (in {0} or the axes of a frame {k}), screw or body form, of a frame's origin or of a point fixed
  on it, task rows selected; the same matrices as :mod:`jacserve.kinematics.jacobian_dot` computes
  one configuration at a time through Pinocchio;
* :func:`analytical_jacobians_dot`: the analytical form's ``J̇_A = [J̇_0,v; Ė J_0,ω + E J̇_0,ω]``
  (:mod:`jacserve.kinematics.analytical`), from the batched ``J_0``, ``J̇_0`` and the whole-array
  rate maps of :mod:`jacserve.core.orientation_batch`;
* :func:`accelerations`: ``[a; α] = J_0 q̈ + J̇_0 q̇`` [m/s², rad/s²] with ``Qddot`` ``(N, n)``
  [rad/s² or m/s²]: the classical acceleration of the frame's origin (or point) and the angular
  acceleration, in {0}'s axes or, re-expressed, in {k}'s (``R_k_0`` times the vector, as
  :mod:`jacserve.analysis.acceleration`).

Both run one compiled kernel (:mod:`jacserve.kinematics._dotkernels`, numba) on the chain plans of
:mod:`jacserve.kinematics.fast`: the forward kinematics vectorized over chunks of configurations,
then per configuration the joint screws ``S_j``, their rates ``Ṡ_j = V_j x S_j`` (``V_j`` the twist of
the body carrying joint j), the conventional form at the point and the rotation into {k}.
Prismatic and mimic joints are handled as in the first-order kernels. Where numba is missing,
disabled (``JACSERVE_DISABLE_NUMBA=1``) or fails to compile, the same algorithm runs in NumPy
(:mod:`jacserve.kinematics._dotnumpy`), silently; :func:`jacserve.kinematics.fast.backend` says which.

The inputs here are checked by the caller (:mod:`jacserve.analysis.second_order`) for shape;
values are checked finite on the way by the kernel (``checked=False``) or before.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from ..core.conventions import Form, natural_frame
from ..core.errors import ConfigurationError
from . import fast
from .buffers import check_out

if TYPE_CHECKING:  # pragma: no cover
    from .model import KinematicModel

__all__ = ["accelerations", "analytical_jacobians_dot", "jacobians_dot", "status", "warm_up"]

_VARIANT = {Form.CONVENTIONAL: 0, Form.SCREW: 1, Form.BODY: 2}
_IN_K = 3
_state: dict = {"kernels": None, "reason": None, "first_call_s": None}


def _kernels():
    """The compiled second-order kernels, or ``None`` (numba missing, disabled or failing)."""
    if fast.backend() != "numba" or _state["reason"] is not None:
        return None
    if _state["kernels"] is None:
        try:
            from . import _dotkernels
        except Exception as exc:  # broken against this NumPy/LLVM
            _state["reason"] = f"numba failed: {type(exc).__name__}: {exc}"
            return None
        _state["kernels"] = _dotkernels
    return _state["kernels"]


def status() -> dict:
    """``backend`` (``numba`` or ``numpy``) of the second-order kernel, why not numba, first call [s]."""
    kernels = _kernels()
    reason = _state["reason"] or fast.status()["reason"]
    return {
        "backend": "numba" if kernels is not None else "numpy",
        "reason": None if kernels is not None else reason,
        "first_call_s": _state["first_call_s"],
    }


def _run(args: tuple, N: int) -> float | None:
    """Run the kernel on ``args``; its non-finite flag, or ``None`` when the NumPy twin must run."""
    kernels = _kernels()
    if kernels is None:
        return None
    first = _state["first_call_s"] is None
    t0 = time.perf_counter()
    try:
        with fast.kernel_lock():
            result = kernels.launch(kernels.dot_kernel, args, N)
    except Exception as exc:  # a numba typing/lowering failure: the NumPy twin instead
        if not first:
            raise
        _state["kernels"], _state["reason"] = None, f"numba failed: {type(exc).__name__}: {exc}"
        return None
    if first:
        _state["first_call_s"] = time.perf_counter() - t0
    return result


def warm_up() -> dict:
    """Compile (or load from numba's disk cache) the second-order kernel now, on a tiny problem.

    Returns :func:`status`. One call types every variant: the form, the mode and the point are
    values, not types, of the kernel's arguments. Without numba, the NumPy twins are imported
    instead (a service worker's task then opens no module file).
    """
    if _kernels() is None:  # the NumPy twins (and fast's, under them) imported now, not in a task
        from . import _dotnumpy  # noqa: F401

        return status()
    geom = np.zeros((1, 14))
    geom[0, [0, 4, 8, 12]] = 1.0
    ints = np.array([[0, 0, 1]], dtype=np.int64)
    tip = np.r_[np.eye(3).ravel(), np.zeros(3)]
    Q = np.zeros((1, 1))
    rows = np.arange(6, dtype=np.int64)
    _run((Q, Q, Q, geom, ints, tip, geom, ints, tip, 0, np.zeros(4), rows, 0, np.empty(6)), 1)
    return status()


def _input(A) -> np.ndarray:
    """``A`` as a C-contiguous, writeable float64 array (the type the kernel is compiled for)."""
    A = np.ascontiguousarray(A, dtype=np.float64)
    return A if A.flags.writeable else A.copy()


def _point4(point: np.ndarray | None) -> np.ndarray:
    """``(x, y, z, flag)``: the point [m] and 1.0, or zeros (the frame's origin)."""
    return np.zeros(4) if point is None else np.r_[np.asarray(point, dtype=float), 1.0]


def _raise_nonfinite(robot: KinematicModel, arrays: dict) -> None:
    """Raise the one-line error naming the first non-finite value of the named arrays."""
    for what, A in arrays.items():
        robot.configurations(A, what=what)
    raise ConfigurationError("the inputs hold a non-finite value; every value must be a finite number")


def _chains(robot: KinematicModel, frame: str, natural: str, in_k: bool):
    chain = fast.plan(robot, frame)
    return chain, (fast.plan(robot, natural) if in_k else chain)


def jacobians_dot(
    robot: KinematicModel,
    Q: np.ndarray,
    Qdot: np.ndarray,
    frame: str,
    form: Form,
    idx: np.ndarray,
    expressed_in: str | None = None,
    point: np.ndarray | None = None,
    out: np.ndarray | None = None,
    checked: bool = True,
) -> np.ndarray:
    """``J̇`` ``(N, m, n)`` of ``frame`` (or of ``point`` on it, [m] in its coordinates) along ``Qdot``.

    Args:
        robot: the model.
        Q: ``(N, n)`` float64 configurations [rad or m], shape checked.
        Qdot: ``(N, n)`` float64 joint rates [rad/s or m/s], shape checked.
        frame: the end-effector frame {n}, checked.
        form: a :class:`~jacserve.core.conventions.Form`.
        idx: the task rows, indices into the form's six.
        expressed_in: conventional form only: {k}, checked (default {0}).
        point: 3 coordinates [m] in ``frame``'s frame, or ``None``; the screw form ignores it.
        out: optional ``(N, m, n)`` float64 buffer, overwritten and returned.
        checked: whether the values are known finite; if not, the kernel checks them on the way
            and a non-finite one raises :class:`~jacserve.core.errors.ConfigurationError`.
    """
    natural = natural_frame(form, frame, robot.base_frame, expressed_in)
    in_k = form is Form.CONVENTIONAL and natural != robot.base_frame
    Q, Qdot = _input(Q), _input(Qdot)
    shape = (Q.shape[0], idx.size, robot.n)
    out = fast.fresh_output(shape) if out is None else check_out(out, shape)
    if Q.shape[0] == 0:
        return out
    chain, k_chain = _chains(robot, frame, natural, in_k)
    variant = _IN_K if in_k else _VARIANT[form]
    point = None if form is Form.SCREW else point
    buf = out if out.flags.c_contiguous else np.empty(shape)
    geo = (chain.geom, chain.ints, chain.kernel_tip, k_chain.geom, k_chain.ints, k_chain.kernel_tip)
    args = (Q, Qdot, Qdot, *geo, variant, _point4(point), idx, 0, buf.reshape(-1))
    flag = _run(args, Q.shape[0])
    if flag is not None:
        if not checked and flag != 0.0:
            _raise_nonfinite(robot, {"Q": Q, "Qdot": Qdot})
        if buf is not out:
            out[...] = buf
        return out
    if not checked:
        for what, A in (("Q", Q), ("Qdot", Qdot)):
            robot.configurations(A, what=what)
    from . import _dotnumpy  # numba unavailable: the same algorithm in NumPy, block by block

    return _dotnumpy.jacobians_dot(Q, Qdot, chain, k_chain, variant, idx, point, out)


def accelerations(
    robot: KinematicModel,
    Q: np.ndarray,
    Qdot: np.ndarray,
    Qddot: np.ndarray,
    frame: str,
    idx: np.ndarray,
    expressed_in: str | None = None,
    point: np.ndarray | None = None,
    checked: bool = True,
) -> np.ndarray:
    """``[a; α] = J_0 q̈ + J̇_0 q̇`` ``(N, m)`` [m/s², rad/s²] of ``frame``'s origin (or ``point``).

    Arguments as for :func:`jacobians_dot` (conventional form), with ``Qddot`` ``(N, n)`` joint
    accelerations [rad/s² or m/s²]; ``idx`` indexes ``[a; α]``'s six components. With
    ``expressed_in`` {k} the vectors are given in {k}'s axes.
    """
    natural = natural_frame(Form.CONVENTIONAL, frame, robot.base_frame, expressed_in)
    in_k = natural != robot.base_frame
    Q, Qdot, Qddot = _input(Q), _input(Qdot), _input(Qddot)
    out = np.empty((Q.shape[0], idx.size))
    if Q.shape[0] == 0:
        return out
    chain, k_chain = _chains(robot, frame, natural, in_k)
    geo = (chain.geom, chain.ints, chain.kernel_tip, k_chain.geom, k_chain.ints, k_chain.kernel_tip)
    args = (Q, Qdot, Qddot, *geo, _IN_K if in_k else 0, _point4(point), idx, 1, out.reshape(-1))
    flag = _run(args, Q.shape[0])
    if flag is not None:
        if not checked and flag != 0.0:
            _raise_nonfinite(robot, {"Q": Q, "Qdot": Qdot, "Qddot": Qddot})
        return out
    if not checked:
        for what, A in (("Q", Q), ("Qdot", Qdot), ("Qddot", Qddot)):
            robot.configurations(A, what=what)
    from . import _dotnumpy  # numba unavailable: the same algorithm in NumPy, block by block

    return _dotnumpy.accelerations(Q, Qdot, Qddot, chain, k_chain, in_k, idx, point, out)


def analytical_jacobians_dot(
    robot: KinematicModel,
    Q: np.ndarray,
    Qdot: np.ndarray,
    frame: str,
    orientation,
    idx: np.ndarray,
    point: np.ndarray | None = None,
    out: np.ndarray | None = None,
    checked: bool = True,
) -> np.ndarray:
    """The analytical ``J̇_A`` ``(N, m, n)`` of ``frame`` (or ``point`` on it) for ``orientation``.

    Args:
        robot: the model.
        Q: ``(N, n)`` float64 configurations [rad or m], shape checked.
        Qdot: ``(N, n)`` float64 joint rates [rad/s or m/s], shape checked.
        frame: the end-effector frame {n}, checked.
        orientation: ``rpy``, ``quaternion`` or ``exponential`` (of ``R_0_n``).
        idx: rows of ``[vx vy vz`` then the orientation's rates``]``.
        point: 3 coordinates [m] in ``frame``'s frame, or ``None`` (its origin).
        out: optional ``(N, m, n)`` float64 buffer, overwritten and returned.
        checked: whether the values are known finite (as for :func:`jacobians_dot`).

    Raises:
        SingularError: a configuration at its representation's singularity (the first named).
    """
    from ..core.orientation_batch import rate_maps, rate_maps_dot

    J_0_dot = jacobians_dot(
        robot, Q, Qdot, frame, Form.CONVENTIONAL, np.arange(6), None, point, None, checked
    )
    J_0 = fast.jacobians(robot, Q, frame, Form.CONVENTIONAL)  # Q now known finite
    R, _ = fast.poses(robot, Q, frame)
    if point is not None:  # v_P = v_n + ω x (R_0_n r)
        arm = np.einsum("nij,j->ni", R, np.asarray(point, dtype=float))
        J_0[:, :3] -= np.cross(arm[:, :, None], J_0[:, 3:], axis=1)
    omega = np.einsum("nrc,nc->nr", J_0[:, 3:], np.asarray(Qdot, dtype=float))
    E, E_dot = rate_maps(R, orientation), rate_maps_dot(R, orientation, omega)
    J_A_dot = np.concatenate((J_0_dot[:, :3], E_dot @ J_0[:, 3:] + E @ J_0_dot[:, 3:]), axis=1)
    shape = (Q.shape[0], idx.size, robot.n)
    out = np.empty(shape) if out is None else check_out(out, shape)
    out[...] = J_A_dot[:, idx]
    return out
