"""The FastAPI app of ``jacserve view``: the page, the arm at q, the report at q.

Routes (all on the one model the command was started with):

* ``GET /``: the page (:mod:`.page`); ``GET /plotly.js``: plotly's JavaScript, from the installed
  package (the page works offline);
* ``GET /api/state?q=a,b,…``: the arm at q — ``figure`` (the plotly figure of
  :func:`jacserve.present.view3d.figure`), ``readouts`` (σ_min of J and of the scaled J,
  manipulability, condition number, rank, singular, kind) and ``q``;
* ``POST /api/report`` ``{"q": [...]}``: writes the ``analyze`` report at q into the report folder
  and answers ``{"path", "q"}``.

A bad q is a 422 ``{"error": {"code", "message"}}`` naming what is valid; the server goes on.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from fastapi import FastAPI, Request
from fastapi.responses import HTMLResponse, JSONResponse, Response

from ..core.errors import InputError, JacserveError
from ..core.parsing import parse_vector
from ..core.results import jsonable
from ..present import report as html_report
from ..present import scene as arm_scene
from ..present import view3d
from ..present.meshes import arm_meshes
from ..usecases.analyze import analyze
from .page import page

if TYPE_CHECKING:  # pragma: no cover
    from ..robot import Robot

__all__ = ["ViewSession", "create_app"]


class ViewSession:
    """The model, frame and rows the view shows, and where its reports go.

    ``degrees``: the page's sliders of revolute and continuous joints are in degrees (the page
    converts them to radians before it asks; every route stays in SI units). ``meshes``: draw the
    links' meshes (read once, here: :func:`jacserve.present.meshes.arm_meshes`); ``False``: sticks
    only. :attr:`mesh_warnings` names each mesh file that could not be drawn.
    """

    def __init__(
        self,
        robot: Robot,
        frame: str | None,
        rows,
        report_dir: Path,
        q=None,
        degrees: bool = False,
        meshes: bool = True,
    ) -> None:
        self.robot = robot
        self.degrees = bool(degrees)
        self.frame = robot.resolve_frame(frame)
        self.rows = rows if rows is not None else robot.default_rows
        self.report_dir = Path(report_dir)
        self.q0 = robot.neutral() if q is None else robot.configuration(q)
        self.meshes = arm_meshes(robot) if meshes else None
        self.mesh_warnings = self.meshes.warnings() if self.meshes is not None else []
        # The view's axes stay still while the arm moves (the box around the arm at its first q,
        # grown only when the arm leaves it), and its camera frames the arm at its first q.
        self._first = arm_scene.arm_scene(robot, self.q0, self.frame, self.rows, self.meshes)
        self.box = view3d.view_box(self._first)
        self.camera = view3d.camera_on(self._first, *self.box)
        self._count = 0
        self._lock = threading.Lock()

    def joints(self) -> list[dict]:
        """Each joint's slider: name, range (the sampling range), start value, unit, ``si``.

        The range and start are in the unit shown: deg for revolute and continuous joints under
        ``degrees``, else rad, and m for prismatic joints; ``si`` is the SI value of one shown unit
        (π/180 for deg, else 1).
        """
        lo, hi = self.robot.sampling_range()
        out = []
        for i, j in enumerate(self.robot.joints):
            unit = "m" if j.type == "prismatic" else "deg" if self.degrees else "rad"
            si = np.pi / 180.0 if unit == "deg" else 1.0
            out.append(
                {
                    "name": j.name,
                    "lo": _shown(lo[i] / si),
                    "hi": _shown(hi[i] / si),
                    "value": _shown(self.q0[i] / si),
                    "unit": unit,
                    "si": si,
                }
            )
        return out

    def state(self, q: np.ndarray) -> dict:
        """The arm at q: the plotly figure and the readouts (see the module docstring)."""
        sc = arm_scene.arm_scene(self.robot, q, self.frame, self.rows, self.meshes)
        s = sc.singularity
        scaled = s.scaled_singular_values if s.scaled_singular_values is not None else s.singular_values
        readouts = {
            "sigma_min": float(s.singular_values[-1]),
            "sigma_min_scaled": float(scaled[-1]),
            "manipulability": float(s.manipulability),
            "condition_number": s.condition_number,
            "rank": s.rank,
            "singular": "yes" if s.singular else "no",
            "kind": s.kind or ("—" if not s.singular else "unclassified"),
        }
        with self._lock:
            box = view3d.view_box(sc, self.box)
            if not all(np.array_equal(a, b) for a, b in zip(box, self.box)):
                self.box, self.camera = box, view3d.camera_on(self._first, *box)
            box, camera = self.box, self.camera
        figure = json.loads(view3d.figure(sc, box=box, camera=camera).to_json())
        return {"q": q, "rows": s.rows, "readouts": readouts, "figure": figure}

    def write_report(self, q: np.ndarray) -> Path:
        """Write the ``analyze`` report at q into the report folder; return its path."""
        result = analyze(self.robot, q, self.frame, self.rows)
        text, _ = html_report.build(
            self.robot,
            result,
            command=f"jacserve view {self.robot.name} (report button)",
            meshes=self.meshes is not None,
        )
        with self._lock:
            self._count += 1
            path = self.report_dir / f"{self.robot.name}-view-{self._count:03d}.html"
        self.report_dir.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        return path

    def configuration(self, values) -> np.ndarray:
        """A q from the page, checked (one value per joint, finite)."""
        return self.robot.configuration(values)


def _shown(value: float) -> float:
    """A slider value to 12 significant digits: 30°, not 29.999999999999996° from the radians."""
    return float(f"{float(value):.12g}")


def _error(exc: JacserveError) -> JSONResponse:
    return JSONResponse({"error": {"code": exc.code, "message": str(exc)}}, status_code=422)


def create_app(session: ViewSession) -> FastAPI:
    """The view's app over ``session`` (routes in the module docstring)."""
    app = FastAPI(title=f"jacserve view: {session.robot.name}", docs_url=None, redoc_url=None)
    plotly_js = view3d.plotly_js()

    @app.get("/", response_class=HTMLResponse)
    def index() -> str:
        return page(
            session.robot.name, session.frame, tuple(session.state(session.q0)["rows"]), session.joints()
        )

    @app.get("/plotly.js")
    def script() -> Response:
        return Response(plotly_js, media_type="text/javascript", headers={"cache-control": "max-age=3600"})

    @app.get("/api/state")
    def state(q: str = "") -> Response:
        try:
            values = session.configuration(parse_vector(q, "q")) if q else session.q0
            return JSONResponse(jsonable(session.state(values)))
        except JacserveError as exc:
            return _error(exc)

    @app.post("/api/report")
    async def report(request: Request) -> Response:
        try:
            try:
                body = await request.json()
            except ValueError:
                raise InputError('the body must be JSON: {"q": [numbers, one per joint]}') from None
            if not isinstance(body, dict) or "q" not in body:
                raise InputError('the body must be {"q": [numbers, one per joint]}')
            values = session.configuration(body["q"])
            path = session.write_report(values)
            return JSONResponse({"path": str(path), "q": jsonable(values)})
        except JacserveError as exc:
            return _error(exc)
        except OSError as exc:
            return _error(InputError(f"cannot write the report into {session.report_dir}: {exc.strerror}"))

    return app
