"""Which singular curve of a grid scan each of its singular configurations lies on.

A grid scan (:func:`jacserve.analysis.scan.scan` with ``grid``) sweeps two joints; in that plane the
singular configurations form curves (the red lines of the manipulability map). A grid node is on a
curve where ``det J`` changes sign between it and a neighbour (a square Jacobian), or where its scaled
``σ_min`` is below the scan's threshold times the largest on the grid (the map's own contour level).
Those nodes, joined to their four neighbours, make the curves: one connected set each. A revolute
joint swept over a full turn joins its first and last grid values (−π and π are one angle), so a
curve that leaves the map on one side and comes back on the other is one curve. Each singular
configuration belongs to the curve of the nearest such node.
"""

from __future__ import annotations

from collections import deque
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ..core.results import ScanResult
    from ..kinematics.model import KinematicModel

__all__ = ["singular_curves"]

_FULL_TURN = 2 * np.pi - 1e-9  # [rad]: a sweep at least this wide closes on itself


def _on_a_curve(grid: dict, threshold: float) -> np.ndarray:
    """``(steps, steps)`` booleans: the grid nodes next to a singular curve."""
    smin = np.asarray(grid["sigma_min"], dtype=float)
    marked = smin <= threshold * float(np.max(smin))
    det = grid.get("det")
    if det is not None:
        sign = np.sign(np.asarray(det, dtype=float))
        change_a = sign[1:, :] * sign[:-1, :] <= 0  # between nodes (i, j) and (i + 1, j)
        change_b = sign[:, 1:] * sign[:, :-1] <= 0
        marked[1:, :] |= change_a
        marked[:-1, :] |= change_a
        marked[:, 1:] |= change_b
        marked[:, :-1] |= change_b
    return marked


def _periodic(model: KinematicModel, grid: dict) -> tuple[bool, bool]:
    """Whether each swept joint is an angle swept over a full turn."""
    out = []
    for name, values in zip(grid["joints"], grid["values"]):
        joint = model.joints[model.joint_names.index(name)]
        out.append(joint.type != "prismatic" and float(values[-1] - values[0]) >= _FULL_TURN)
    return out[0], out[1]


def _components(marked: np.ndarray, periodic: tuple[bool, bool]) -> np.ndarray:
    """Label (1, 2, …) each 4-connected set of marked nodes; 0 where unmarked.

    Along a periodic axis the first and last values are one angle: their nodes are neighbours.
    """
    steps_a, steps_b = marked.shape
    labels = np.zeros(marked.shape, dtype=int)
    count = 0
    for start in zip(*np.nonzero(marked)):
        if labels[start]:
            continue
        count += 1
        labels[start] = count
        todo = deque([start])
        while todo:
            i, j = todo.popleft()
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                a, b = i + di, j + dj
                if periodic[0]:
                    a %= steps_a
                if periodic[1]:
                    b %= steps_b
                if 0 <= a < steps_a and 0 <= b < steps_b and marked[a, b] and not labels[a, b]:
                    labels[a, b] = count
                    todo.append((a, b))
    return labels


def singular_curves(model: KinematicModel, result: ScanResult) -> tuple[int, ...]:
    """The curve (1, 2, …) each of ``result.points`` lies on, numbered in the order points meet them.

    Args:
        model: the model scanned (for which swept joints are angles).
        result: a grid scan (``result.grid`` with its fields).

    Returns:
        One curve number per point, in ``result.points`` order; ``()`` when no points.

    Raises:
        ValueError: ``result`` is not a grid scan.
    """
    grid = result.grid
    if grid is None or grid.get("sigma_min") is None:
        raise ValueError("singular curves are those of a grid scan")
    if not result.points:
        return ()
    periodic = np.array(_periodic(model, grid))
    labels = _components(_on_a_curve(grid, result.threshold), tuple(periodic))
    va, vb = (np.asarray(v, dtype=float) for v in grid["values"])
    ia, ib = (model.joint_names.index(j) for j in grid["joints"])
    span = np.array([va[-1] - va[0] or 1.0, vb[-1] - vb[0] or 1.0])
    nodes = np.argwhere(labels > 0)
    if not len(nodes):  # nothing on the grid reaches the curve level: one set of points
        return (1,) * len(result.points)
    coords = np.c_[va[nodes[:, 0]], vb[nodes[:, 1]]] / span  # range-normalised
    found: list[int] = []
    renumber: dict[int, int] = {}
    for p in result.points:
        d = np.abs(coords - np.array([p.q[ia], p.q[ib]]) / span)
        d = np.where(periodic, np.minimum(d % 1.0, 1.0 - d % 1.0), d)  # a full turn: the shorter way
        label = int(labels[tuple(nodes[int(np.argmin(np.sum(d * d, axis=1)))])])
        found.append(renumber.setdefault(label, len(renumber) + 1))
    return tuple(found)
