"""The page of ``jacserve view``: a slider per joint, the 3D view, the measures, a report button.

The page loads plotly's JavaScript from the view's own server (``/plotly.js``, the copy inside the
installed plotly package), so it works offline. Every slider move asks ``/api/state`` for the arm
at the new q (one request in flight at a time; the latest q wins) and redraws with
``Plotly.react``; the button posts the current q to ``/api/report``. Each slider is in its joint's
unit as shown (degrees under ``jacserve view --deg``); the script asks the server in radians and metres.
"""

from __future__ import annotations

import html
import json

__all__ = ["page"]

_CSS = """
body{font-family:system-ui,sans-serif;margin:0;display:flex;color:#222}
#side{width:330px;padding:1em;border-right:1px solid #ddd;height:100vh;overflow:auto;box-sizing:border-box}
#main{flex:1;min-width:0}label{display:block;font-size:.85em;margin-top:.6em}
input[type=range]{width:100%}table{border-collapse:collapse;font-size:.85em;margin-top:1em;width:100%}
td{border-bottom:1px solid #eee;padding:.2em .3em}td:last-child{text-align:right;font-family:monospace}
button{margin-top:1em;padding:.4em .8em}
#status{font-size:.8em;color:#555;margin-top:.5em;word-break:break-all}
.singular{color:#d62728;font-weight:bold}
"""

_SCRIPT = """
const joints = JOINTS;
let busy = false, pending = false;
// The sliders show each joint in its unit (deg, rad or m); the server is asked in SI (rad, m).
function q() { return joints.map(j => Number(document.getElementById('q-' + j.name).value) * j.si); }
function fmt(x) {
  if (x === null) return '∞';
  if (Number.isInteger(x) && Math.abs(x) < 1e6) return String(x);
  return Math.abs(x) < 1e-3 && x !== 0 ? Number(x).toExponential(2) : Number(x).toPrecision(4);
}
function show(s) {
  Plotly.react('view', s.figure.data, s.figure.layout, {displaylogo: false, responsive: true});
  for (const [k, v] of Object.entries(s.readouts)) {
    const el = document.getElementById('r-' + k);
    if (el) el.textContent = typeof v === 'number' || v === null ? fmt(v) : String(v);
  }
  document.getElementById('r-kind').className = s.readouts.singular === 'yes' ? 'singular' : '';
}
async function update() {
  if (busy) { pending = true; return; }
  busy = true;
  try {
    const r = await fetch('api/state?q=' + q().join(','));
    const s = await r.json();
    if (r.ok) show(s); else document.getElementById('status').textContent = s.error.message;
  } finally {
    busy = false;
    if (pending) { pending = false; update(); }
  }
}
for (const j of joints) {
  const el = document.getElementById('q-' + j.name);
  el.addEventListener('input', () => {
    document.getElementById('v-' + j.name).textContent = Number(el.value).toFixed(3);
    update();
  });
}
document.getElementById('report').addEventListener('click', async () => {
  const r = await fetch('api/report', {method: 'POST', headers: {'content-type': 'application/json'},
                                       body: JSON.stringify({q: q()})});
  const s = await r.json();
  document.getElementById('status').textContent = r.ok ? 'report written to ' + s.path : s.error.message;
});
update();
"""

#: The readouts beside the sliders: id -> label (the ``readouts`` keys of ``/api/state``).
READOUTS = {
    "sigma_min": "σ_min (of J, its units)",
    "sigma_min_scaled": "σ_min (scaled, dimensionless)",
    "manipulability": "manipulability w = ∏σ",
    "condition_number": "condition number",
    "rank": "rank",
    "singular": "singular",
    "kind": "singularity kind",
}


def page(model: str, frame: str, rows: tuple[str, ...], joints: list[dict]) -> str:
    """The HTML page.

    Args:
        model: the model's name.
        frame: the end-effector frame.
        rows: the task rows of the measures.
        joints: per joint ``{"name", "lo", "hi", "value", "unit"}`` (the slider's range and start,
            in ``unit``) and optionally ``si``, the SI value of one ``unit`` (π/180 for deg; default 1).
    """
    sliders = "".join(
        f'<label for="q-{html.escape(j["name"])}">{html.escape(j["name"])} [{j["unit"]}]: '
        f'<span id="v-{html.escape(j["name"])}">{j["value"]:.3f}</span></label>'
        f'<input type="range" id="q-{html.escape(j["name"])}" min="{j["lo"]!r}" max="{j["hi"]!r}" '
        f'step="{(j["hi"] - j["lo"]) / 1000!r}" value="{j["value"]!r}">'
        for j in joints
    )
    readouts = "".join(
        f'<tr><td>{html.escape(label)}</td><td id="r-{key}">…</td></tr>' for key, label in READOUTS.items()
    )
    script = _SCRIPT.replace(
        "JOINTS", json.dumps([{"name": j["name"], "si": j.get("si", 1.0)} for j in joints])
    )
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>jacserve view: {html.escape(model)}</title><style>{_CSS}</style>"
        '<script src="plotly.js"></script></head><body>'
        f'<div id="side"><h2>{html.escape(model)}</h2><p>frame <code>{html.escape(frame)}</code> · '
        f"task rows {html.escape(','.join(rows))}</p>{sliders}<table>{readouts}</table>"
        '<button id="report">Write the report at this q</button><div id="status"></div></div>'
        f'<div id="main"><div id="view" style="height:96vh"></div></div><script>{script}</script>'
        "</body></html>\n"
    )
