"""plotly.js for the report and ``jacserve view``: the gl3d partial bundle, vendored, never a CDN.

The file ``vendor/plotly-gl3d-3.7.0.min.js.gz`` is the npm package ``plotly.js-gl3d-dist-min``'s
minified script (MIT), gzip-compressed; its provenance, checksums and how to update it are in
src/jacserve/present/vendor/README.md. It defines the trace types in :data:`TRACE_TYPES`; the 3D
view uses ``scatter3d``, ``surface`` and ``mesh3d``. Uncompressed it is 1.7 MB (plotly's full
bundle: 4.7 MB); compressed, 0.54 MB, which the report embeds as base64
(:mod:`jacserve.present.embed3d`).
"""

from __future__ import annotations

import base64
import gzip
from functools import cache
from pathlib import Path

__all__ = ["SHA256", "TRACE_TYPES", "VERSION", "compressed", "compressed_base64", "javascript"]

#: The plotly.js version of the bundle: the one the plotly Python package 6.9 embeds.
VERSION = "3.7.0"
#: sha256 of the uncompressed script, as published (src/jacserve/present/vendor/README.md).
SHA256 = "fa6ebaf365ea5ad46a9843ea98fb2635c998558b9d876578aa12f765f823cc3d"
#: The trace types the bundle defines (its npm package's README).
TRACE_TYPES = ("cone", "isosurface", "mesh3d", "scatter", "scatter3d", "streamtube", "surface", "volume")

_FILE = Path(__file__).with_name("vendor") / f"plotly-gl3d-{VERSION}.min.js.gz"


@cache
def compressed() -> bytes:
    """The gzip-compressed script, as vendored (0.54 MB)."""
    return _FILE.read_bytes()


@cache
def compressed_base64() -> str:
    """:func:`compressed` in base64, for an HTML page (0.72 MB of ASCII)."""
    return base64.b64encode(compressed()).decode("ascii")


@cache
def javascript() -> str:
    """The script itself (1.7 MB of JavaScript), for a ``<script src>`` that a server answers."""
    return gzip.decompress(compressed()).decode("utf-8")
