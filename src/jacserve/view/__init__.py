"""``jacserve view MODEL``: a live page on loopback with a slider per joint (FastAPI + plotly).

:mod:`.app` builds the FastAPI app (the page, the state of the arm at q, the report at q),
:mod:`.page` the page itself and :mod:`.server` the command's options and its runner.
"""

from __future__ import annotations

__all__: list[str] = []
