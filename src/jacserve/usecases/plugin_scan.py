"""Whether an installed distribution may declare entry points of a group: a cheap look first.

:func:`importlib.metadata.entry_points` imports the email and zip machinery and parses the metadata
of every installed distribution: 25 to 35 ms of a CLI command's start-up, where most installs have
no jacserve plug-in at all. :func:`may_declare` looks where importlib.metadata looks, in each
``sys.path`` directory, at the ``*.dist-info`` and ``*.egg-info`` folders (and an ``.egg`` folder's
``EGG-INFO``), and reads their ``entry_points.txt`` for the group's section header ``[group]``.

It answers ``False`` only when no such file names the group, so that the caller may skip
importlib.metadata: then there is no entry point of the group to load. Whatever it cannot look into
cheaply answers ``True`` and leaves the answer to importlib.metadata: a file on ``sys.path`` (a zip
or an egg), a finder on ``sys.meta_path`` other than the path finder that finds distributions. A
``True`` is no promise (the header may be in a comment, or the distribution shadowed).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable
from importlib.machinery import PathFinder

__all__ = ["may_declare"]

_INFO_SUFFIXES = (".dist-info", ".egg-info")
_BACKPORT_PATH_FINDER = ("importlib_metadata", "MetadataPathFinder")


def may_declare(group: str, paths: Iterable[str] | None = None) -> bool:
    """Whether a distribution on ``paths`` (default ``sys.path``) may declare entry points in ``group``."""
    if any(not _on_the_path(finder) and hasattr(finder, "find_distributions") for finder in sys.meta_path):
        return True  # distributions found elsewhere than on the path: only importlib.metadata knows
    header = f"[{group}]".encode()
    for entry in sys.path if paths is None else paths:
        root = os.fspath(entry) or "."  # "" is the working directory, as for importlib.metadata
        try:
            children = os.listdir(root)
        except NotADirectoryError:
            return True  # a zip or egg file on the path: importlib.metadata looks inside it
        except OSError:
            continue  # a missing directory holds no distribution
        egg = os.path.basename(os.path.normpath(root)).lower().endswith(".egg")
        for name in children:
            low = name.lower()
            if (low.endswith(_INFO_SUFFIXES) or (egg and low == "egg-info")) and _names(
                os.path.join(root, name, "entry_points.txt"), header
            ):
                return True
    return False


def _on_the_path(finder) -> bool:
    """Whether ``finder`` finds distributions only in the ``sys.path`` directories this scan reads.

    That is the standard library's path finder, and the ``importlib_metadata`` backport's
    ``MetadataPathFinder``, which it puts on ``sys.meta_path`` when imported (Dask imports it).
    """
    kind = type(finder)
    return finder is PathFinder or (kind.__module__, kind.__name__) == _BACKPORT_PATH_FINDER


def _names(path: str, header: bytes) -> bool:
    """Whether the file at ``path`` exists and holds ``header`` (a section ``[group]``)."""
    try:
        with open(path, "rb") as file:
            return header in file.read()
    except OSError:  # no entry points (most distributions), or an egg-info that is a file
        return False
