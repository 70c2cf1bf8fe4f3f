r"""Batched second order on the facade: ``robot.jacobians_dot`` and ``robot.accelerations``.

:class:`BatchedSecondOrder` is the part of :class:`jacserve.Robot` that checks a batch of
configurations ``Q`` ``(N, n)`` [rad or m], joint rates ``Qdot`` [rad/s or m/s] and joint
accelerations ``Qddot`` [rad/s² or m/s²], the frame, form, rows and point, and hands them to the
compiled kernels of :mod:`jacserve.kinematics.fast_dot`. The results are the batched twins of the
single-configuration :meth:`jacserve.Robot.jacobian_dot` (conventional, screw, body or analytical
form) and :meth:`jacserve.Robot.acceleration`, with the same keyword arguments and the same labels,
as bare arrays: ``(N, m, n)`` and ``(N, m)``.

Every bad input is a one-line :class:`~jacserve.core.errors.ConfigurationError` or
:class:`~jacserve.core.errors.InputError`: a wrong shape, a non-finite value (naming the array, the
row and the joint), batches of different lengths, an unknown form, frame, row or orientation; a
configuration at its orientation representation's singularity is a one-line
:class:`~jacserve.core.errors.SingularError` naming it.
"""

from __future__ import annotations

import numpy as np

from ..core.conventions import ANALYTICAL, Form, natural_frame, parse_form, select_rows
from ..core.errors import ConfigurationError, InputError
from ..core.orientation import ORIENTATION_LABELS, parse_orientation
from ..kinematics.point import parse_point
from .acceleration import acceleration_rows

__all__ = ["BatchedSecondOrder"]

_FLOAT64 = np.dtype(np.float64)


class BatchedSecondOrder:
    """Mixin of a :class:`~jacserve.kinematics.model.KinematicModel`: batched ``J̇`` and accelerations."""

    def _batch(self, A, what: str, N: int | None = None) -> tuple[np.ndarray, bool]:
        """``A`` as a float64 ``(N, n)`` batch and whether its values were checked finite.

        A float64 ``(N, n)`` array is taken as it is (the kernel checks its values on the way);
        anything else is checked here. ``N``: the length it must have (that of ``Q``).
        """
        if type(A) is np.ndarray and A.dtype is _FLOAT64 and A.ndim == 2 and A.shape[1] == self.n:
            arr, checked = A, False
        else:
            arr, checked = self.configurations(A, what=what), True
        if N is not None and arr.shape[0] != N:
            raise ConfigurationError(
                f"{what} has {arr.shape[0]} rows and Q has {N}: give one row per configuration", field=what
            )
        return arr, checked

    def _batches(self, arrays: dict) -> tuple[list[np.ndarray], bool]:
        """The named batches (the first is ``Q``), all of its length; whether all were checked."""
        out, checked, N = [], True, None
        for what, A in arrays.items():
            arr, ok = self._batch(A, what, N)
            N = arr.shape[0] if N is None else N
            out.append(arr)
            checked = checked and ok
        return out, checked

    def jacobians_dot(
        self,
        Q,
        Qdot,
        frame: str | None = None,
        form: str | Form = Form.CONVENTIONAL,
        expressed_in: str | None = None,
        rows=None,
        point=None,
        orientation: str | None = None,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """Batched ``J̇ = d/dt J_form(q + t q̇)``: ``Q``, ``Qdot`` ``(N, n)`` -> ``(N, m, n)``.

        Args:
            Q: configurations ``(N, n)`` [rad or m] (one ``(n,)`` is a batch of one).
            Qdot: joint rates ``(N, n)`` [rad/s or m/s], one row per configuration.
            frame: end-effector frame {n} (default: :attr:`default_frame`).
            form: ``conventional`` ``[v; w]``, ``screw`` ``[w; v_o]``, ``body`` ``[w_b; v_b]`` or
                ``analytical`` (linear rows, then the rates of ``orientation``, in {0}).
            expressed_in: conventional form only: the frame {k} whose axes the rows use.
            rows: task-row selection, e.g. ``"vx,vy"`` (default all six).
            point: ``J̇`` of this point fixed on ``frame``, x, y, z [m] in its coordinates (the
                screw form's reference point is the base origin whatever the point).
            orientation: with ``form="analytical"``: ``rpy``, ``quaternion`` or ``exponential``.
            out: optional float64 ``(N, m, n)`` buffer, overwritten and returned.

        Row ``i`` is :meth:`jacobian_dot` ``(Q[i], Qdot[i], …).matrix``
        (:mod:`jacserve.kinematics.fast_dot`).
        """
        (Q, Qdot), checked = self._batches({"Q": Q, "Qdot": Qdot})
        frame, r = self.resolve_frame(frame), parse_point(point)
        from ..kinematics import fast_dot  # the batched kernels: imported on first use

        if form == ANALYTICAL or orientation is not None:
            orientation, idx = self._analytical(form, orientation, expressed_in, rows)
            return fast_dot.analytical_jacobians_dot(self, Q, Qdot, frame, orientation, idx, r, out, checked)
        form = parse_form(form)
        self.frame_id(natural_frame(form, frame, self.base_frame, expressed_in))
        idx = np.asarray(select_rows(rows, form)[0], dtype=np.int64)
        return fast_dot.jacobians_dot(self, Q, Qdot, frame, form, idx, expressed_in, r, out, checked)

    def _analytical(self, form, orientation, expressed_in, rows):
        """The checked orientation and row indices of an analytical request (as the single J̇'s)."""
        from ..kinematics.analytical import analytical_rows

        if form != ANALYTICAL or orientation is None:
            raise InputError(
                "orientation (rpy, quaternion or exponential) goes with the analytical form, and the "
                "analytical form needs one",
                field="orientation",
            )
        orientation = parse_orientation(orientation)
        if expressed_in is not None and expressed_in != self.base_frame:
            raise InputError(
                f"the analytical form is in {self.base_frame!r} by definition (the orientation is of "
                "R_0_n); expressed_in applies to the conventional form",
                field="expressed_in",
            )
        idx, _ = analytical_rows(rows, ("vx", "vy", "vz") + ORIENTATION_LABELS[orientation])
        return orientation, np.asarray(idx, dtype=np.int64)

    def accelerations(
        self, Q, Qdot, Qddot, frame: str | None = None, expressed_in: str | None = None, rows=None, point=None
    ) -> np.ndarray:
        """Batched ``[a; α] = J q̈ + J̇ q̇``: ``Q``, ``Qdot``, ``Qddot`` ``(N, n)`` -> ``(N, m)``.

        Args:
            Q: configurations ``(N, n)`` [rad or m].
            Qdot: joint rates ``(N, n)`` [rad/s or m/s].
            Qddot: joint accelerations ``(N, n)`` [rad/s² or m/s²].
            frame: the end-effector frame (default :attr:`default_frame`).
            expressed_in: the frame whose axes the result uses (default the base).
            rows: components, e.g. ``"ax,ay"`` (or the twist labels ``vx,vy``; default all six:
                ``ax ay az`` [m/s²], ``alphax alphay alphaz`` [rad/s²]).
            point: a point fixed on ``frame``, x, y, z [m] in its coordinates.

        Row ``i`` is :meth:`acceleration` ``(Q[i], Qdot[i], Qddot[i], …).acceleration``.
        """
        (Q, Qdot, Qddot), checked = self._batches({"Q": Q, "Qdot": Qdot, "Qddot": Qddot})
        frame = self.resolve_frame(frame)
        self.frame_id(natural_frame(Form.CONVENTIONAL, frame, self.base_frame, expressed_in))
        idx = np.asarray(acceleration_rows(rows)[0], dtype=np.int64)
        r = parse_point(point)
        from ..kinematics import fast_dot  # the batched kernels: imported on first use

        return fast_dot.accelerations(self, Q, Qdot, Qddot, frame, idx, expressed_in, r, checked)
