"""A plotly figure in an offline HTML page: its div, its data as JSON, plotly.js embedded compressed.

:func:`html_fragment` writes, for one figure:

* the ``<div>`` plotly draws into;
* the figure as JSON in a ``<script type="application/json">`` (:func:`figure_json`: the traces'
  coordinates in single precision, 7 significant digits, ample for a drawing in metres);
* plotly.js (:mod:`jacserve.present.plotly_bundle`), gzip-compressed and base64-encoded in a
  ``<script type="application/gzip;base64">``, once per page: a small script decodes it, lets the
  browser decompress it (``DecompressionStream``: Chrome and Edge 80, Firefox 113, Safari 16.4 and
  later), runs it and calls ``Plotly.newPlot``.

Nothing is fetched: the page works from one file, offline. Once drawn, the div carries
``data-jacserve-plot="drawn"``; where the browser cannot draw it, the div says why in words.
"""

from __future__ import annotations

import base64
import json

import numpy as np

from . import plotly_bundle

__all__ = ["BUNDLE_ID", "figure_json", "html_fragment"]

#: The id of the ``<script>`` element holding the compressed plotly.js.
BUNDLE_ID = "jacserve-plotly-gz"
_CONFIG = {"displaylogo": False, "responsive": True}

# Reads the figure, loads plotly.js once per page (from the compressed copy unless the page
# already has it) and draws; on failure, says so in the div.
_LOADER = """(function () {
  var div = document.getElementById(%(div)s);
  var figure = JSON.parse(document.getElementById(%(data)s).textContent);
  function draw() {
    return Plotly.newPlot(div, figure.data, figure.layout, %(config)s).then(function () {
      div.setAttribute("data-jacserve-plot", "drawn");
    });
  }
  function fail(error) {
    div.setAttribute("data-jacserve-plot", "failed");
    div.textContent = "The 3D view could not be drawn here (" + error + "). It needs JavaScript, " +
      "WebGL and DecompressionStream: Chrome or Edge 80, Firefox 113, Safari 16.4 or later.";
  }
  if (!window.jacservePlotly) {
    window.jacservePlotly = window.Plotly ? Promise.resolve() : (async function () {
      var text = atob(document.getElementById(%(bundle)s).textContent.trim());
      var bytes = new Uint8Array(text.length);
      for (var i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
      var gunzip = new DecompressionStream("gzip");
      var writer = gunzip.writable.getWriter();
      writer.write(bytes);
      writer.close();
      (0, eval)(await new Response(gunzip.readable).text());
    })();
  }
  window.jacservePlotly.then(draw).catch(fail);
})();"""


def _single(value):
    """A trace's coordinates in single precision: typed arrays as float32, numbers to 7 digits."""
    if isinstance(value, dict):
        if value.get("dtype") == "f8" and isinstance(value.get("bdata"), str):
            data = np.frombuffer(base64.b64decode(value["bdata"]), dtype="<f8").astype("<f4")
            return {**value, "dtype": "f4", "bdata": base64.b64encode(data.tobytes()).decode("ascii")}
        return {k: _single(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_single(v) for v in value]
    if isinstance(value, float):
        return float(f"{value:.7g}")
    return value


def figure_json(fig, single: bool = True) -> str:
    """The figure's JSON (``{"data", "layout"}``), safe inside a ``<script>`` element.

    Args:
        fig: a plotly figure.
        single: the traces' numbers in single precision (:func:`_single`); the layout as it is.
    """
    from plotly.io.json import to_json_plotly

    d = fig.to_plotly_json()
    data = [_single(trace) for trace in d["data"]] if single else d["data"]
    text = to_json_plotly({"data": data, "layout": d["layout"]})
    # "<", ">" and "&" only occur inside JSON strings: escaped, no text can close the element.
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def html_fragment(fig, div_id: str, include_js: bool = True) -> str:
    """The figure as an HTML fragment that draws itself offline (module docstring).

    Args:
        fig: a plotly figure.
        div_id: the HTML id of its div (its JSON's element: ``div_id + "-data"``).
        include_js: embed plotly.js (a page needs it once); ``False``: the page loads plotly.js itself,
            before this fragment.
    """
    height = fig.layout.height
    style = f"height:{int(height)}px;width:100%" if height else "height:100%;width:100%"
    data_id = f"{div_id}-data"
    parts = [
        f'<div id="{div_id}" class="plotly-graph-div" style="{style}"></div>',
        f'<script type="application/json" id="{data_id}">{figure_json(fig)}</script>',
    ]
    if include_js:
        parts.append(
            f'<script type="application/gzip;base64" id="{BUNDLE_ID}">'
            f"{plotly_bundle.compressed_base64()}</script>"
        )
    loader = _LOADER % {
        "div": json.dumps(div_id),
        "data": json.dumps(data_id),
        "bundle": json.dumps(BUNDLE_ID),
        "config": json.dumps(_CONFIG),
    }
    parts.append(f"<script>{loader}</script>")
    return "".join(parts)
