"""The arguments every analysis command shares, built in one place for every parser.

MODEL (and how a .xacro is expanded), ``--q``, ``--deg``, ``--frame`` and ``--json``, with their
help texts.
"""

from __future__ import annotations

import argparse

__all__ = ["DEG_HELP", "MESHES_HELP", "MODEL_HELP", "Q_HELP", "meshes_arg", "model_args", "xacro_args"]

Q_HELP = (
    "joint positions [rad|m, or deg with --deg], model joint order: 0.3,0.9 or (0.3, 0.9) or [0.3,0.9]; "
    "pi/2 allowed (default: neutral, i.e. zero, or the midpoint of limits that exclude zero)"
)
#: What a MODEL may be, as every command's help says it.
MODEL_HELP = "URDF, .xacro or MJCF .xml path, bundled or example-robot-data name"
DEG_HELP = "angles in degrees: --q (and --qdot in deg/s) read and joint angles shown; JSON stays in rad"


MESHES_HELP = (
    "draw the arm as sticks only: no meshes from the URDF's <visual> elements (default: the meshes are "
    "read, found through package:// and --package-path, and drawn)"
)


def meshes_arg(p: argparse.ArgumentParser) -> None:
    """``--no-meshes``: the 3D view (``analyze --report``, ``view``) draws sticks only."""
    p.add_argument("--no-meshes", dest="no_meshes", action="store_true", help=MESHES_HELP)


def xacro_args(p: argparse.ArgumentParser) -> None:
    """``--xacro-arg`` and ``--package-path``: how a ``.xacro`` MODEL is expanded."""
    p.add_argument(
        "--xacro-arg",
        action="append",
        metavar="NAME:=VALUE",
        help="a .xacro MODEL's argument (repeatable; default: the file's own defaults)",
    )
    p.add_argument(
        "--package-path",
        action="append",
        metavar="DIR",
        help="where $(find PKG) and package://PKG look for PKG: a .xacro's includes, the meshes of "
        "the 3D view (repeatable; ROS_PACKAGE_PATH too)",
    )


def model_args(p: argparse.ArgumentParser, q: bool = True, deg_help: str = DEG_HELP) -> None:
    """MODEL with its xacro options, and (``q``) ``--q``, ``--deg`` and ``--frame``; then ``--json``."""
    p.add_argument("model", metavar="MODEL", help=MODEL_HELP)
    xacro_args(p)
    if q:
        p.add_argument("--q", help=Q_HELP)
        p.add_argument("--deg", action="store_true", help=deg_help)
        p.add_argument("--frame", help="end-effector frame (default: the model's tip; case-insensitive)")
    p.add_argument("--json", action="store_true", help="machine-readable JSON on stdout")
