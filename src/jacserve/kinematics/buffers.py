"""Caller-supplied output arrays (``out=``), checked before any path writes into them.

The Pinocchio loop of :mod:`jacserve.kinematics.jacobian` and the batched kernels of
:mod:`jacserve.kinematics.fast` take the same ``out=`` buffers and refuse a wrong one the same way.
"""

from __future__ import annotations

import numpy as np

from ..core.errors import InputError

__all__ = ["check_out"]


def check_out(out: np.ndarray | None, shape: tuple[int, ...], what: str = "out") -> np.ndarray:
    """``out`` checked (float64, ``shape``, writeable), or a new array of that shape.

    Raises:
        InputError: ``out`` is not a writeable float64 array of ``shape`` (``what`` names it).
    """
    if out is None:
        return np.empty(shape)
    if (
        not isinstance(out, np.ndarray)
        or out.shape != shape
        or out.dtype != np.float64
        or not out.flags.writeable
    ):
        got = f"{out.dtype} {out.shape}" if isinstance(out, np.ndarray) else type(out).__name__
        raise InputError(f"{what} must be a writeable float64 array of shape {shape}, got {got}")
    return out
