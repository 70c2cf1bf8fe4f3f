"""The model registry: bundled arms and example-robot-data arms, frozen and import-time cheap.

A MODEL spec is resolved, in this order, as

1. a path to a URDF, ``.xacro`` or MJCF file;
2. a bundled model name (``models/`` in the repository, shipped inside the wheel);
3. an example-robot-data robot name (``ur5``, ``panda``, …), looked up under the installed
   ``cmeel.prefix/share/example-robot-data/robots/`` (example-robot-data 6.x ships data only).

No file is touched at import time; directories are located on first use.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from ..core.errors import ModelNotFoundError, UnsupportedModelError

__all__ = [
    "BUNDLED",
    "EXAMPLE_ROBOT_DATA",
    "NOT_ARMS",
    "ModelEntry",
    "ResolvedModel",
    "bundled_dir",
    "example_robot_data_dir",
    "find_entry",
    "resolve",
    "unknown_model_message",
]


@dataclass(frozen=True)
class ModelEntry:
    """One named model.

    Attributes:
        name: the name users type.
        source: ``bundled`` or ``example-robot-data``.
        path: the URDF's path inside its source directory.
        default_frame: end-effector frame used when none is given (``None``: the user must choose).
        lock: joints locked at a value [rad or m] (e.g. gripper fingers), as ``(name, value)`` pairs.
        summary: one line on what the model is or demonstrates.
        default_rows: task rows of the model's natural task (``None``: all six), used by the
            task-level analyses (singularity, inverse velocity, analyze) when no rows are given.
    """

    name: str
    source: str
    path: str
    default_frame: str | None
    lock: tuple[tuple[str, float], ...] = ()
    summary: str = ""
    default_rows: str | None = None


_UR = "ur_description/urdf/"
BUNDLED: tuple[ModelEntry, ...] = (
    ModelEntry(
        "planar-2r",
        "bundled",
        "planar_2r.urdf",
        "tip",
        summary="seed 2-link planar arm, l1 = 0.5 m, l2 = 0.3 m, rows vx,vy",
        default_rows="vx,vy",
    ),
    ModelEntry(
        "planar-3r",
        "bundled",
        "planar_3r.urdf",
        "tip",
        summary="3-link planar arm (0.5, 0.4, 0.3 m): redundant for rows vx,vy",
        default_rows="vx,vy",
    ),
    ModelEntry(
        "cylindrical-rpp",
        "bundled",
        "cylindrical_rpp.urdf",
        "tip",
        summary="revolute base + prismatic lift + prismatic reach (prismatic columns)",
    ),
    ModelEntry(
        "spherical-wrist-6r",
        "bundled",
        "spherical_wrist_6r.urdf",
        "tool0",
        summary="6R anthropomorphic arm with a spherical wrist (wrist/elbow/shoulder singularities)",
    ),
)

EXAMPLE_ROBOT_DATA: tuple[ModelEntry, ...] = (
    ModelEntry("ur3", "example-robot-data", _UR + "ur3_robot.urdf", "tool0", summary="Universal Robots UR3"),
    ModelEntry(
        "ur3_limited",
        "example-robot-data",
        _UR + "ur3_joint_limited_robot.urdf",
        "tool0",
        summary="UR3, joint-limited",
    ),
    ModelEntry(
        "ur3_gripper",
        "example-robot-data",
        _UR + "ur3_gripper.urdf",
        "tool0",
        summary="UR3 with gripper links",
    ),
    ModelEntry("ur5", "example-robot-data", _UR + "ur5_robot.urdf", "tool0", summary="Universal Robots UR5"),
    ModelEntry(
        "ur5_limited",
        "example-robot-data",
        _UR + "ur5_joint_limited_robot.urdf",
        "tool0",
        summary="UR5, joint-limited",
    ),
    ModelEntry(
        "ur5_gripper",
        "example-robot-data",
        _UR + "ur5_gripper.urdf",
        "tool0",
        summary="UR5 with gripper links",
    ),
    ModelEntry(
        "ur10", "example-robot-data", _UR + "ur10_robot.urdf", "tool0", summary="Universal Robots UR10"
    ),
    ModelEntry(
        "ur10_limited",
        "example-robot-data",
        _UR + "ur10_joint_limited_robot.urdf",
        "tool0",
        summary="UR10, joint-limited",
    ),
    ModelEntry(
        "panda",
        "example-robot-data",
        "panda_description/urdf/panda.urdf",
        "panda_hand_tcp",
        lock=(("panda_finger_joint1", 0.0),),
        summary="Franka Emika Panda, 7 joints (fingers locked closed)",
    ),
    ModelEntry(
        "kinova",
        "example-robot-data",
        "kinova_description/robots/kinova.urdf",
        "j2s6s200_end_effector",
        summary="Kinova Jaco2 6-DOF (three continuous joints)",
    ),
    ModelEntry(
        "z1",
        "example-robot-data",
        "z1_description/urdf/z1.urdf",
        "gripperStator",
        lock=(("jointGripper", 0.0),),
        summary="Unitree Z1, 6 joints (gripper locked)",
    ),
    ModelEntry(
        "xarm7",
        "example-robot-data",
        "xarm_description/urdf/xarm7.urdf",
        "link_eef",
        summary="UFACTORY xArm7, 7 joints",
    ),
    ModelEntry(
        "so100",
        "example-robot-data",
        "so_arm_description/urdf/so100.urdf",
        "gripper",
        lock=(("gripper", 0.0),),
        summary="SO-100 arm, 5 joints (jaw locked)",
    ),
    ModelEntry(
        "so101",
        "example-robot-data",
        "so_arm_description/urdf/so101.urdf",
        "gripper_frame_link",
        lock=(("gripper", 0.0),),
        summary="SO-101 arm, 5 joints (jaw locked)",
    ),
    ModelEntry(
        "finger_edu",
        "example-robot-data",
        "finger_edu_description/robots/finger_edu.urdf",
        "finger_tip_link",
        summary="TriFinger-edu single finger, 3 joints",
    ),
    ModelEntry(
        "talos_left_arm",
        "example-robot-data",
        "talos_data/robots/talos_left_arm.urdf",
        "gripper_left_base_link",
        lock=(("gripper_left_joint", 0.0),),
        summary="TALOS left arm, 6 joints (gripper and its mimic joints locked)",
    ),
    ModelEntry(
        "double_pendulum",
        "example-robot-data",
        "double_pendulum_description/urdf/double_pendulum.urdf",
        "link2",
        summary="double pendulum, 2 revolute joints",
    ),
    ModelEntry(
        "double_pendulum_continuous",
        "example-robot-data",
        "double_pendulum_description/urdf/double_pendulum_continuous.urdf",
        "link2",
        summary="double pendulum, 2 continuous joints",
    ),
    ModelEntry(
        "double_pendulum_simple",
        "example-robot-data",
        "double_pendulum_description/urdf/double_pendulum_simple.urdf",
        "link3",
        summary="double pendulum with a tip link",
    ),
    ModelEntry(
        "asr_twodof",
        "example-robot-data",
        "asr_twodof_description/urdf/TwoDofs.urdf",
        "Tip",
        summary="ASR planar two-DOF arm",
    ),
    ModelEntry(
        "baxter",
        "example-robot-data",
        "baxter_description/urdf/baxter.urdf",
        None,
        summary="Rethink Baxter, two arms on a fixed torso (--frame left_hand_link or right_hand_link)",
    ),
    ModelEntry(
        "allegro_right_hand",
        "example-robot-data",
        "allegro_hand_description/urdf/allegro_right_hand.urdf",
        None,
        summary="Allegro right hand, four fingers on a fixed palm (choose a fingertip --frame)",
    ),
    ModelEntry(
        "allegro_left_hand",
        "example-robot-data",
        "allegro_hand_description/urdf/allegro_left_hand.urdf",
        None,
        summary="Allegro left hand, four fingers on a fixed palm (choose a fingertip --frame)",
    ),
)

_FLOATING = "a floating-base robot (legged or humanoid)"
_MOBILE = "a mobile manipulator (its base is not fixed)"
_AERIAL = "an aerial robot or aerial manipulator (floating base)"
#: example-robot-data robots that are not fixed-base arms, with the reason they are not served by name.
NOT_ARMS: dict[str, str] = {
    **{
        n: _FLOATING
        for n in (
            "a1",
            "go1",
            "go2",
            "b1",
            "anymal",
            "anymal_c",
            "laikago",
            "solo",
            "solo12",
            "hyq",
            "bolt",
            "quadruped",
            "talos",
            "talos_box",
            "talos_full",
            "talos_full_box",
            "talos_legs",
            "icub",
            "icub_reduced",
            "romeo",
            "simple_humanoid",
            "simple_humanoid_classical",
            "g1",
            "alex",
            "alexander",
            "human",
            "cassie",
        )
    },
    **{
        n: _MOBILE
        for n in (
            "tiago",
            "tiago_dual",
            "tiago_no_hand",
            "tiago_pro",
            "pr2",
            "centauro",
            "b1_z1",
            "anymal_kinova",
        )
    },
    **{n: _AERIAL for n in ("hector", "iris", "borinot", "hextilt")},
}


@dataclass(frozen=True)
class ResolvedModel:
    """A MODEL spec resolved to a file: where it is and, for named models, its registry entry."""

    spec: str
    path: Path
    entry: ModelEntry | None
    package_dirs: tuple[Path, ...]

    @property
    def name(self) -> str:
        """The registry name, or the file's stem for a path."""
        return self.entry.name if self.entry else self.path.stem


def _norm(name: str) -> str:
    return name.strip().lower().replace("-", "_")


def bundled_dir() -> Path:
    """Directory of the bundled URDFs: inside the installed package, else the repository's ``models/``.

    A wheel holds them in ``jacserve/_models`` (pyproject's force-include), beside this module's
    package ``jacserve/model/``; a source tree in ``models/`` beside ``src/``.
    """
    package = Path(__file__).resolve().parents[1]  # .../jacserve (this file: jacserve/model/registry.py)
    packaged = package / "_models"
    if packaged.is_dir():
        return packaged
    return package.parents[1] / "models"


@lru_cache(maxsize=1)
def example_robot_data_dir() -> Path | None:
    """The installed example-robot-data ``robots/`` directory, or ``None`` if it is not installed."""
    tail = Path("cmeel.prefix", "share", "example-robot-data", "robots")

    def candidates():
        yield from (Path(p) for p in sys.path if p)
        import sysconfig  # only if sys.path has none: it loads the build configuration

        paths = sysconfig.get_paths()
        yield from (Path(paths[k]) for k in ("purelib", "platlib"))

    for base in candidates():
        robots = base / tail
        if robots.is_dir():
            return robots
    # Older layouts (ROS or conda installs) keep share/ beside lib/.
    share = Path(sys.prefix, "share", "example-robot-data", "robots")
    return share if share.is_dir() else None


def find_entry(name: str) -> ModelEntry | None:
    """The bundled or example-robot-data entry called ``name`` (case, ``-`` and ``_`` ignored)."""
    key = _norm(name)
    for entry in (*BUNDLED, *EXAMPLE_ROBOT_DATA):
        if _norm(entry.name) == key:
            return entry
    return None


def resolve(spec: str) -> ResolvedModel:
    """Resolve a MODEL spec (path, bundled name or example-robot-data name) to a URDF file.

    Raises:
        ModelNotFoundError: nothing matches; the message suggests the closest names
            (:mod:`difflib`) and points at ``jacserve models``, without the directories searched.
        UnsupportedModelError: an example-robot-data robot that is not a fixed-base arm.
    """
    spec = str(spec)
    path = Path(spec).expanduser()
    if path.is_file():
        return ResolvedModel(spec, path, None, (path.resolve().parent,))
    if path.is_dir() and ("/" in spec or (find_entry(spec) is None and _norm(spec) not in NOT_ARMS)):
        raise ModelNotFoundError(_directory_message(spec, path))
    if path.suffix.lower() in (".urdf", ".xml", ".xacro") or "/" in spec:
        raise ModelNotFoundError(f"no such URDF file: {spec}")
    entry = find_entry(spec)
    erd = example_robot_data_dir()
    if entry is not None:
        if entry.source == "bundled":
            return ResolvedModel(spec, bundled_dir() / entry.path, entry, (bundled_dir(),))
        if erd is None:
            raise ModelNotFoundError(
                f"{spec!r} is an example-robot-data model, but example-robot-data is not installed "
                "(pip install example-robot-data)"
            )
        return ResolvedModel(spec, erd / entry.path, entry, (erd, erd.parent.parent))
    if _norm(spec) in NOT_ARMS:
        raise UnsupportedModelError(
            f"{spec!r} is {NOT_ARMS[_norm(spec)]}; jacserve analyses fixed-base arms. To treat its "
            "root link as fixed anyway, pass the URDF file's path"
        )
    raise ModelNotFoundError(unknown_model_message(spec, erd is not None))


def _directory_message(spec: str, path: Path) -> str:
    """The one line for a MODEL that is a directory: what MODEL may be, and the model files in it."""
    try:
        found = sorted(p.name for p in path.iterdir() if p.suffix.lower() in (".urdf", ".xacro", ".xml"))
    except OSError:
        found = []
    inside = f"; it holds {', '.join(found[:3])}{', …' if len(found) > 3 else ''}" if found else ""
    return (
        f"{spec} is a directory, not a model: MODEL is a URDF or .xacro file, an MJCF .xml file, a "
        f"bundled model name or an example-robot-data name (`jacserve models` lists the names){inside}"
    )


def unknown_model_message(spec: str, with_example_robot_data: bool = True) -> str:
    """The one short line for a MODEL spec that names nothing: the closest names, if any."""
    names = [e.name for e in (*BUNDLED, *EXAMPLE_ROBOT_DATA)]
    by_key = {_norm(n): n for n in names}
    from difflib import get_close_matches  # on use: only an unknown name needs suggestions

    close = [by_key[k] for k in get_close_matches(_norm(spec), list(by_key), n=3, cutoff=0.6)]
    hint = f"did you mean {' or '.join(map(repr, close))}? " if close else ""
    missing = "" if with_example_robot_data else " (example-robot-data is not installed)"
    return (
        f"unknown model {spec!r}: not a URDF file nor a model name; {hint}"
        f"`jacserve models` lists the names{missing}"
    )
