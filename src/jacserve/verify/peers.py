"""The peer libraries of ``jacserve bench --peers``: each one's Jacobian of a model's frame.

Three libraries compute the same geometric Jacobian as Pinocchio's ``computeFrameJacobian(...,
LOCAL_WORLD_ALIGNED)``: the linear velocity of the frame's origin and the angular velocity, both
in the base frame {0}, rows ``[v; w]`` (the conventional form of docs/conventions.md). Each
adapter here builds the peer's model of one frame once and returns a call that computes N
Jacobians as an ``(N, 6, n)`` float64 array, columns in the model's joint order; timing them is
:mod:`jacserve.verify.bench`'s.

* **pytorch_kinematics** is batched: one ``SerialChain.jacobian`` call on an ``(N, n)`` float64
  tensor. Its URDF parser rounds every joint origin (xyz, rpy) to float32, which leaves ~1e-8 of
  error in the Jacobian whatever dtype the chain is moved to afterwards; so the adapter builds the
  chain itself from the canonical URDF's joints with the library's own ``Frame``, ``Joint``,
  ``Link`` and ``Transform3d`` (its own rpy-to-quaternion conversion) in float64, and leaves the
  kinematics to the library.
* **roboticstoolbox** loops in Python: ``ETS.jacob0(q)`` (its C extension) per configuration, on
  the ETS from the base to the frame's link (``Robot.ets(end=...)``), read by its own URDF parser.
* **MuJoCo** loops in Python: ``mj_kinematics``, ``mj_comPos`` and ``mj_jacBody`` per
  configuration. Its URDF import fuses fixed links into their parents by default (the tool frame
  would vanish) and refuses massless moving bodies; :func:`mujoco_urdf` turns the fusion off and
  bounds the masses (which no kinematic quantity depends on) before MuJoCo compiles the model.

None of the three models mimic joints (MuJoCo would need equality constraints, the other two drop
the coupling): such a chain is reported as unsupported (:func:`unsupported`), not timed wrong.
The peers are optional (``pip install "jacserve[peers]"``); nothing here imports one at module
level.
"""

from __future__ import annotations

import importlib.util
import io
from collections.abc import Callable, Sequence
from importlib.metadata import PackageNotFoundError, version

import defusedxml.ElementTree as SafeET
import numpy as np

from ..core.errors import InputError, UnsupportedModelError

__all__ = [
    "APIS",
    "DISTRIBUTIONS",
    "PEERS",
    "build",
    "column_index",
    "gather_columns",
    "installed",
    "mujoco_urdf",
    "peer_version",
    "runtime_note",
    "unsupported",
]

#: Peers timed with ``--peers``: import name -> how to install it.
PEERS = {
    "pytorch_kinematics": "pip install pytorch-kinematics",
    "roboticstoolbox": "pip install roboticstoolbox-python",
    "mujoco": "pip install mujoco",
}
#: Import name -> the distribution that provides it (for its version).
DISTRIBUTIONS = {
    "pytorch_kinematics": "pytorch-kinematics",
    "roboticstoolbox": "roboticstoolbox-python",
    "mujoco": "mujoco",
}
#: What each adapter calls, as the bench's output says it.
APIS = {
    "pytorch_kinematics": "batched: one SerialChain.jacobian call on an (N, n) float64 tensor "
    "(chain built in float64: its URDF parser rounds origins to float32)",
    "roboticstoolbox": "looped in Python: ETS.jacob0(q) per configuration (C extension)",
    "mujoco": "looped in Python: mj_kinematics + mj_comPos + mj_jacBody per configuration",
}
#: The compiler options :func:`mujoco_urdf` gives MuJoCo: keep fixed links as bodies, no visuals,
#: masses and inertias bounded away from zero (MuJoCo refuses massless moving bodies).
_MUJOCO_COMPILER = {
    "fusestatic": "false",
    "discardvisual": "true",
    "boundmass": "1e-6",
    "boundinertia": "1e-12",
}
#: URDF joint type -> pytorch_kinematics joint type.
_PK_TYPES = {"revolute": "revolute", "continuous": "revolute", "prismatic": "prismatic", "fixed": "fixed"}


def installed(name: str) -> bool:
    """Whether the peer ``name`` (an import name of :data:`PEERS`) can be imported."""
    return importlib.util.find_spec(name) is not None


def peer_version(name: str) -> str | None:
    """The installed version of the peer ``name`` (of its distribution), None if unknown."""
    try:
        return version(DISTRIBUTIONS[name])
    except (PackageNotFoundError, KeyError):
        return None


def runtime_note(name: str) -> str | None:
    """What else decides the peer's speed here: for pytorch_kinematics, torch's version and threads."""
    if name != "pytorch_kinematics" or importlib.util.find_spec("torch") is None:
        return None
    import torch

    return f"torch {torch.__version__}, {torch.get_num_threads()} intra-op threads, CPU"


# ---------------------------------------------------------------------------------- pure helpers
def mujoco_urdf(xml: str) -> str:
    """URDF text that MuJoCo compiles into the same kinematics, every link kept as a body.

    Drops ``<visual>`` and ``<collision>`` (mesh paths MuJoCo would try to open; no Jacobian
    depends on geometry) and any ``<mujoco>`` block, then adds one ``<mujoco><compiler .../>``
    with :data:`_MUJOCO_COMPILER`: ``fusestatic="false"`` keeps a link hung on fixed joints (the
    tool frame) as its own body, ``boundmass``/``boundinertia`` let massless links compile.
    Joints, origins, axes and limits pass through unchanged.
    """
    root = SafeET.fromstring(xml)
    if root.tag != "robot":
        raise InputError(f"not a URDF: the root element is <{root.tag}>, expected <robot>")
    for parent in list(root.iter()):
        for child in list(parent):
            if child.tag in ("visual", "collision") or (parent is root and child.tag == "mujoco"):
                parent.remove(child)
    block = SafeET.fromstring("<mujoco/>")
    compiler = SafeET.fromstring("<compiler/>")
    compiler.attrib.update(_MUJOCO_COMPILER)
    block.append(compiler)
    root.insert(0, block)
    return SafeET.tostring(root, encoding="unicode")


def unsupported(robot, frame: str) -> str | None:
    """Why no peer can model the chain to ``frame`` (a mimic joint on it), or None."""
    mimics = [j.name for j in robot.chain_joints(frame) if j.mimic is not None]
    if mimics:
        return (
            f"mimic joint(s) {', '.join(mimics)} on the chain to {frame!r}: the peers do not model "
            "the coupling (MuJoCo would need equality constraints)"
        )
    return None


def column_index(peer_joints: Sequence[str], joint_names: Sequence[str]) -> np.ndarray:
    """For each of the model's columns, the peer's column of the same joint, or -1 if it has none.

    A model column the peer lacks is a joint off the frame's chain (a branch of a tree): its
    Jacobian column is zero. A peer joint the model does not know is an error (the two models
    disagree).
    """
    extra = [j for j in peer_joints if j not in joint_names]
    if extra:
        raise InputError(f"the peer's model has joints the model lacks: {', '.join(extra)}")
    where = {name: k for k, name in enumerate(peer_joints)}
    return np.array([where.get(name, -1) for name in joint_names], dtype=np.intp)


def gather_columns(J_peer: np.ndarray, index: np.ndarray) -> np.ndarray:
    """The peer's Jacobians ``(..., 6, m)`` with the model's columns ``(..., 6, n)``: zeros where -1."""
    J_peer = np.asarray(J_peer, dtype=float)
    out = np.zeros(J_peer.shape[:-1] + (len(index),))
    have = index >= 0
    out[..., have] = J_peer[..., index[have]]
    return out


# ---------------------------------------------------------------------------------- the adapters
def build(name: str, robot, frame: str, Q: np.ndarray) -> Callable[[], np.ndarray]:
    """The call computing the Jacobians of ``frame`` at the rows of ``Q`` with the peer ``name``.

    ``Q`` is ``(N, n)`` in the model's joint order; the call returns ``(N, 6, n)`` float64, rows
    ``[v; w]`` of the frame's origin in {0}. Raises :class:`UnsupportedModelError` where the peer
    cannot model the chain, :class:`InputError` for an unknown peer.
    """
    if name not in _BUILDERS:
        raise InputError(f"unknown peer {name!r}; peers: {', '.join(PEERS)}")
    reason = unsupported(robot, frame)
    if reason:
        raise UnsupportedModelError(reason)
    return _BUILDERS[name](robot, frame, np.ascontiguousarray(Q, dtype=float))


def _pk_chain(robot, frame: str):
    """The pytorch_kinematics serial chain from the base to ``frame``'s link, in float64."""
    import pytorch_kinematics as pk
    import torch
    from pytorch_kinematics import transforms as tf

    f64 = torch.float64
    base = robot.chain(frame)[0]
    root = pk.Frame(base, link=pk.Link(base), joint=pk.Joint(dtype=f64))
    parent = root
    for j in robot.chain_joints(frame):
        # The joint's origin, parent link frame -> joint frame, as pytorch_kinematics' URDF parser
        # writes it (quaternion from rpy, "sxyz"), only in float64.
        rot = tf.quaternion_from_euler(torch.tensor(j.rpy, dtype=f64), "sxyz")
        offset = tf.Transform3d(rot=rot, pos=torch.tensor(j.xyz, dtype=f64), dtype=f64)
        joint = pk.Joint(j.name, offset=offset, joint_type=_PK_TYPES[j.type], axis=j.axis, dtype=f64)
        child = pk.Frame(j.child, link=pk.Link(j.child), joint=joint)
        parent.children = [child]
        parent = child
    return pk.SerialChain(pk.Chain(root, dtype=f64), robot.link_of(frame), dtype=f64)


def _pytorch_kinematics(robot, frame: str, Q: np.ndarray) -> Callable[[], np.ndarray]:
    import torch

    chain = _pk_chain(robot, frame)
    index = column_index(chain.get_joint_parameter_names(), robot.joint_names)
    th = np.zeros((len(Q), chain.n_joints))  # the chain's joint variables, in its own order
    for k, p in enumerate(index):
        if p >= 0:
            th[:, p] = Q[:, k]
    th = torch.as_tensor(th)
    if np.array_equal(index, np.arange(robot.n)):
        return lambda: chain.jacobian(th).numpy()  # [v; w] of the frame's origin, base axes
    return lambda: gather_columns(chain.jacobian(th).numpy(), index)


def _roboticstoolbox(robot, frame: str, Q: np.ndarray) -> Callable[[], np.ndarray]:
    import roboticstoolbox as rtb
    from roboticstoolbox.models.URDF.URDFRobot import URDF_read

    elinks, name, _ = URDF_read(io.StringIO(robot.urdf.xml))
    arm = rtb.Robot(elinks, name=name)
    ets = arm.ets(end=robot.link_of(frame))
    # RTB numbers its joint variables itself (jindex); each moving link is named after the URDF
    # link its joint moves, the joint's child.
    by_child = {j.child: j.name for j in robot.joints}
    moving = sorted((link for link in arm.links if link.isjoint), key=lambda link: link.jindex)
    index = column_index([by_child.get(link.name, link.name) for link in moving], robot.joint_names)
    if ets.n != robot.n or not np.array_equal(index, np.arange(robot.n)):
        raise UnsupportedModelError(
            f"the chain to {frame!r} is not all of the model's joints in its order (a tree): not adapted"
        )
    N, n, jacob0 = len(Q), robot.n, ets.jacob0

    def run_peer() -> np.ndarray:
        out = np.empty((N, 6, n))
        for i, q in enumerate(Q):
            out[i] = jacob0(q)  # [v; w] of the end link's origin in the base frame
        return out

    return run_peer


def _mujoco(robot, frame: str, Q: np.ndarray) -> Callable[[], np.ndarray]:
    import mujoco

    model = mujoco.MjModel.from_xml_string(mujoco_urdf(robot.urdf.xml))
    data = mujoco.MjData(model)
    body = model.body(robot.link_of(frame)).id  # kept as a body: fusestatic="false"
    dofs = np.array([model.joint(name).dofadr[0] for name in robot.joint_names])
    qadr = np.array([model.joint(name).qposadr[0] for name in robot.joint_names])
    in_order = np.array_equal(dofs, np.arange(model.nv)) and np.array_equal(qadr, np.arange(model.nq))
    N, n = len(Q), robot.n
    kinematics, com_pos, jac_body = mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_jacBody
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))

    def run_peer() -> np.ndarray:
        out = np.empty((N, 6, n))
        qpos = data.qpos
        for i, q in enumerate(Q):
            if in_order:
                qpos[:] = q
            else:
                qpos[qadr] = q
            kinematics(model, data)
            com_pos(model, data)  # the motion subspaces mj_jac* read
            # Rows 0-2: the translational Jacobian of the body's origin (the frame's origin), rows
            # 3-5 the rotational one, both in world axes = {0} (the URDF's root sits at MuJoCo's world).
            if in_order:
                jac_body(model, data, out[i, :3], out[i, 3:], body)
            else:
                jac_body(model, data, jacp, jacr, body)
                out[i, :3], out[i, 3:] = jacp[:, dofs], jacr[:, dofs]
        return out

    return run_peer


_BUILDERS = {
    "pytorch_kinematics": _pytorch_kinematics,
    "roboticstoolbox": _roboticstoolbox,
    "mujoco": _mujoco,
}
