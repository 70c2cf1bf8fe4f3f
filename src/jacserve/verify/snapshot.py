"""Golden snapshots: every quantity of a model at a fixed set of configurations, in one file.

A snapshot records, at seeded random configurations, the neutral configuration, the corners of
the joints' sampling ranges (all of them up to :data:`MAX_CORNERS`, else that many, seeded) and
the singular configurations a short scan finds (:func:`jacserve.analysis.scan.scan`), for each
frame asked:

* ``position`` — ``p_0_n`` [m]; ``pose`` — ``T_0_n`` (4×4, [m] and dimensionless);
* ``jacobian`` — conventional ``[v; ω]`` in {0}; ``jacobian_local`` — conventional expressed in {n};
  ``jacobian_screw`` — ``[ω; v_o]`` in {0}; ``jacobian_body`` — ``[ω_b; v_b]`` in {n} (6×n each);
* ``jacobian_dot`` — conventional ``J̇`` in {0} along the configuration's seeded ``q̇``;
* ``singular_values`` and ``manipulability`` of the task rows of the conventional Jacobian in {0};
* ``capacity`` — the largest tip force [N]: in the weakest direction, then along the base x, y, z
  axes; ``force_ellipsoid`` — the effort-weighted force ellipsoid's semi-axes [N] (where every
  joint on the chain has an effort limit);

and, once for the arm, ``gravity`` — the generalized gravity torques ``g(q)`` [N·m or N] for
``(0, 0, -9.81)`` m/s². The file is an ``.npz`` (:func:`numpy.savez_compressed`) whose entry
``header`` is JSON text (the metadata: the canonical URDF, hashes, versions, configurations,
what each array is); docs/snapshot-format.md describes it, and ``numpy.load`` with ``json`` reads it.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import platform
import sys
import zipfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np

from ..analysis import capacity as _capacity
from ..analysis import scan as _scan
from ..core.conventions import Form, select_rows
from ..core.errors import InputError, JacserveError
from ..kinematics import dynamics
from ..kinematics.jacobian import jacobian_matrix
from ..kinematics.jacobian_dot import jacobian_dot_matrix
from ..kinematics.model import KinematicModel
from ..model.urdf import canonicalize

__all__ = [
    "GRAVITY",
    "LABELS",
    "MAX_CORNERS",
    "SCAN_SAMPLES",
    "SNAPSHOT_FORMAT",
    "Snapshot",
    "compute",
    "configurations",
    "load",
    "model_of",
    "record",
    "save",
    "versions",
]

#: The format version written in every header (``format``); a reader refuses any other.
SNAPSHOT_FORMAT = 1
#: The header's ``kind``: what marks a file as a jacserve snapshot.
KIND = "jacserve-snapshot"
#: The kinds of configuration, in the order they are recorded.
LABELS = ("seeded", "neutral", "corner", "singular")
#: The most joint-limit corners recorded (all ``2**n`` up to it, else this many, seeded).
MAX_CORNERS = 64
#: Random configurations of the short singularity scan; at most :data:`SCAN_POINTS` are kept.
SCAN_SAMPLES = 300
SCAN_POINTS = 8
#: The gravity of the ``gravity`` quantity [m/s²], base axes.
GRAVITY = (0.0, 0.0, -9.81)
#: The fixed directions of ``capacity`` after the weakest one (base axes).
_DIRECTIONS = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

#: Quantity name -> (form, expressed in: "base" or "frame", unit) of the per-frame quantities.
_FRAME_QUANTITIES = {
    "position": (None, "base", "m"),
    "pose": (None, "base", "m (translation), 1 (rotation)"),
    "jacobian": ("conventional", "base", "m/rad, rad/rad (m/m, rad/m prismatic)"),
    "jacobian_local": ("conventional", "frame", "m/rad, rad/rad (m/m, rad/m prismatic)"),
    "jacobian_screw": ("screw", "base", "m/rad, rad/rad (m/m, rad/m prismatic)"),
    "jacobian_body": ("body", "frame", "m/rad, rad/rad (m/m, rad/m prismatic)"),
    "jacobian_dot": ("conventional", "base", "the Jacobian's units per s"),
    "singular_values": ("conventional", "base", "the Jacobian's units"),
    "manipulability": ("conventional", "base", "product of the singular values"),
    "capacity": (None, "base", "N"),
    "force_ellipsoid": (None, "base", "N"),
}


@dataclass(frozen=True)
class Snapshot:
    """A golden file in memory.

    Attributes:
        header: the JSON-ready metadata (docs/snapshot-format.md lists its keys).
        arrays: quantity key -> array whose first axis is the configuration (the header's ``q``).
    """

    header: dict
    arrays: dict[str, np.ndarray]


def versions() -> dict:
    """The versions that made (or recompute) a snapshot: jacserve, Pinocchio, NumPy, Python."""

    def version(dist: str) -> str | None:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return None

    pin = sys.modules.get("pinocchio")
    return {
        "jacserve": getattr(sys.modules.get("jacserve"), "__version__", None) or version("jacserve"),
        "pinocchio": getattr(pin, "__version__", None) or version("pin"),
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


def _corners(model: KinematicModel, rng: np.random.Generator) -> np.ndarray:
    """Corners of the sampling range: all ``2**n`` up to :data:`MAX_CORNERS`, else that many distinct."""
    lo, hi = model.sampling_range()
    n = model.n
    if 2**n <= MAX_CORNERS:
        bits = (np.arange(2**n)[:, None] >> np.arange(n)[None, :]) & 1
    else:
        seen: dict[tuple, None] = {}
        while len(seen) < MAX_CORNERS:
            seen.setdefault(tuple(rng.integers(0, 2, n).tolist()), None)
        bits = np.array(list(seen))
    return np.where(bits == 1, hi, lo)


def _singular(model: KinematicModel, frame: str, rows, seed: int) -> np.ndarray:
    """The singular configurations a short scan finds (none when the scan cannot run)."""
    try:
        found = _scan.scan(
            model, model.neutral(), frame, rows, samples=SCAN_SAMPLES, seed=seed, max_points=SCAN_POINTS
        )
    except JacserveError:
        return np.zeros((0, model.n))
    return np.array([p.q for p in found.points], dtype=float).reshape(-1, model.n)


def configurations(
    model: KinematicModel, frame: str, rows, samples: int, seed: int
) -> tuple[np.ndarray, list[str], np.ndarray]:
    """The snapshot's configurations ``Q`` ``(N, n)``, their labels and the seeded rates ``Qdot``.

    Seeded uniform samples of the sampling range, the neutral configuration, the corners and the
    singular configurations of a short scan of ``frame`` (task ``rows``); ``Qdot`` uniform in
    [-1, 1] rad/s or m/s, from the same seed.
    """
    rng = np.random.default_rng(seed)
    parts = {
        "seeded": model.random_configurations(samples, rng),
        "neutral": model.neutral()[None, :],
        "corner": _corners(model, rng),
        "singular": _singular(model, frame, rows, seed),
    }
    Q = np.vstack([parts[label] for label in LABELS])
    labels = [label for label in LABELS for _ in range(len(parts[label]))]
    Qdot = rng.uniform(-1.0, 1.0, Q.shape)
    return Q, labels, Qdot


def _has_efforts(model: KinematicModel, frame: str) -> bool:
    try:
        _capacity.effort_limits(model, frame)
    except JacserveError:
        return False
    return True


def _frame_values(model, st, frame: str, qdot: np.ndarray, idx, rows, efforts: bool) -> dict:
    """Every per-frame quantity at one state."""
    T = st.pose(frame)
    T_0_n = np.eye(4)
    T_0_n[:3, :3], T_0_n[:3, 3] = T.R, T.p
    J_0 = jacobian_matrix(st, frame, Form.CONVENTIONAL)
    s = np.linalg.svd(J_0[list(idx)], compute_uv=False)
    out = {
        "position": T.p.copy(),
        "pose": T_0_n,
        "jacobian": J_0,
        "jacobian_local": jacobian_matrix(st, frame, Form.CONVENTIONAL, frame),  # rows in {n}'s axes
        "jacobian_screw": jacobian_matrix(st, frame, Form.SCREW),
        "jacobian_body": jacobian_matrix(st, frame, Form.BODY),
        "jacobian_dot": jacobian_dot_matrix(st, frame, qdot, Form.CONVENTIONAL),
        "singular_values": s,
        "manipulability": np.array([np.prod(s)]),
    }
    force_rows = _capacity.force_rows(rows)
    if efforts and force_rows:  # a pure force: the task rows' linear part are its components
        weakest = _capacity.force_capacity(st, frame, None, force_rows)
        along = [_capacity.force_capacity(st, frame, d, force_rows).max_force for d in _DIRECTIONS]
        out["capacity"] = np.array([weakest.max_force, *along])
        out["force_ellipsoid"] = np.asarray(weakest.ellipsoid.lengths, dtype=float)
    return out


def compute(model: KinematicModel, Q: np.ndarray, Qdot: np.ndarray, frames, rows) -> dict[str, np.ndarray]:
    """Every quantity of a snapshot at ``Q`` (rates ``Qdot``): key -> array, first axis the configuration.

    Keys: ``gravity``, and ``f{k}.{quantity}`` for the k-th frame of ``frames`` (module docstring).
    The same function records a snapshot and recomputes it, so a difference is the model's or the
    libraries', never the procedure's.
    """
    idx = select_rows(rows, Form.CONVENTIONAL)[0]
    efforts = [_has_efforts(model, f) for f in frames]
    values: dict[str, list] = {}
    for q, qdot in zip(Q, Qdot):
        st = model.state(q)
        values.setdefault("gravity", []).append(dynamics.gravity_torques(st, np.array(GRAVITY)))
        for k, frame in enumerate(frames):
            for name, v in _frame_values(model, st, frame, qdot, idx, rows, efforts[k]).items():
                values.setdefault(f"f{k}.{name}", []).append(v)
    return {key: np.array(v, dtype=float) for key, v in values.items()}


def _source_sha256(model: KinematicModel) -> str | None:
    source = getattr(model, "source", None)
    try:
        return hashlib.sha256(Path(source).read_bytes()).hexdigest() if source else None
    except OSError:
        return None


def _quantities(frames, keys) -> dict:
    out = {"gravity": {"quantity": "gravity", "frame": None, "form": None, "expressed_in": "joint space"}}
    out["gravity"]["unit"] = "N·m or N"
    for key in keys:
        if key == "gravity":
            continue
        k, name = key[1:].split(".", 1)
        form, where, unit = _FRAME_QUANTITIES[name]
        frame = frames[int(k)]
        out[key] = {"quantity": name, "frame": frame, "form": form, "unit": unit}
        out[key]["expressed_in"] = frame if where == "frame" else "base"
    return out


def record(robot, frames=None, rows=None, samples: int = 256, seed: int = 0, command: str = "") -> Snapshot:
    """Record a golden snapshot of ``robot`` (a :class:`~jacserve.kinematics.model.KinematicModel`).

    Args:
        robot: the model.
        frames: the frames to record (default: the model's end-effector frame).
        rows: task rows of the singular values, manipulability and capacity (default: the model's).
        samples: seeded random configurations, before the neutral, corner and singular ones.
        seed: the random seed of the samples, the corners beyond :data:`MAX_CORNERS`, the scan and q̇.
        command: the command line that made it (metadata).
    """
    if not isinstance(samples, (int, np.integer)) or not 0 <= samples <= 100_000:
        raise InputError(f"samples must be an integer from 0 to 100000, got {samples!r}", field="samples")
    frames = tuple(robot.resolve_frame(f) for f in (frames or [None]))
    rows = rows if rows is not None else robot.default_rows
    labels_rows = select_rows(rows, Form.CONVENTIONAL)[1]
    Q, labels, Qdot = configurations(robot, frames[0], rows, int(samples), int(seed))
    arrays = compute(robot, Q, Qdot, frames, rows)
    header = {
        "kind": KIND,
        "format": SNAPSHOT_FORMAT,
        "model": robot.name,
        "canonical_urdf": robot.urdf.xml,
        "canonical_sha256": robot.urdf.sha256,
        "source_sha256": _source_sha256(robot),
        # the file's name only: a golden is committed and shared, and a path is this machine's
        "source": Path(robot.source).name if getattr(robot, "source", None) else None,
        "joints": list(robot.joint_names),
        "frames": list(frames),
        "rows": list(labels_rows),
        "samples": int(samples),
        "seed": int(seed),
        "gravity": list(GRAVITY),
        "capacity_directions": ["weakest", *(list(d) for d in _DIRECTIONS)],
        "configurations": labels,
        "q": Q.tolist(),
        "qdot": Qdot.tolist(),
        "versions": versions(),
        "platform": platform.platform(),
        "command": command,
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "quantities": _quantities(frames, arrays),
    }
    return Snapshot(header, arrays)


def save(snapshot: Snapshot, path) -> Path:
    """Write ``snapshot`` to ``path`` (``.npz``, compressed; the header as the JSON text entry ``header``)."""
    path = Path(path)
    text = json.dumps(snapshot.header, separators=(",", ":"))
    with path.open("wb") as f:
        np.savez_compressed(f, header=np.array(text), q=np.array(snapshot.header["q"]), **snapshot.arrays)
    return path


def _not_a_snapshot(path, why: str) -> InputError:
    return InputError(f"{path} is not a readable jacserve snapshot ({why})", field="file")


def load(path) -> Snapshot:
    """Read a snapshot; one-line ``InputError`` for a missing, truncated or foreign file."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no snapshot file {path}", field="file")
    if not zipfile.is_zipfile(path):
        raise _not_a_snapshot(path, "not an .npz archive: truncated, or another kind of file")
    try:
        with np.load(path, allow_pickle=False) as z:
            if "header" not in z.files:
                raise _not_a_snapshot(path, "no header entry")
            header = json.loads(str(z["header"]))
            arrays = {k: z[k] for k in z.files if k not in ("header", "q")}
    except InputError:
        raise
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zipfile.LargeZipFile) as exc:
        raise _not_a_snapshot(
            path, f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        ) from None
    _validate(path, header, arrays)
    return Snapshot(header, arrays)


def _validate(path, header, arrays: dict) -> None:
    """The header is a snapshot's of a known format and every array it names is there, one row per q."""
    if not isinstance(header, dict) or header.get("kind") != KIND:
        raise _not_a_snapshot(path, "its header is not a jacserve snapshot's")
    if header.get("format") != SNAPSHOT_FORMAT:
        raise _not_a_snapshot(
            path, f"format {header.get('format')!r}; this jacserve reads format {SNAPSHOT_FORMAT}"
        )
    needed = ("canonical_urdf", "frames", "rows", "q", "qdot", "configurations", "quantities", "model")
    missing = [k for k in needed if k not in header]
    if missing:
        raise _not_a_snapshot(path, f"its header lacks {', '.join(missing)}")
    N = len(header["q"])
    for key in header["quantities"]:
        if key not in arrays:
            raise _not_a_snapshot(path, f"the array {key!r} is missing")
        if arrays[key].shape[:1] != (N,):
            raise _not_a_snapshot(path, f"the array {key!r} has {arrays[key].shape[:1]} rows, not {N}")


def model_of(snapshot: Snapshot) -> KinematicModel:
    """The model a snapshot recorded, rebuilt from its canonical URDF text."""
    header = snapshot.header
    urdf = canonicalize(header["canonical_urdf"], source=f"the snapshot of {header['model']}")
    return KinematicModel(
        urdf, name=header["model"], default_frame=header["frames"][0] if header["frames"] else None
    )
