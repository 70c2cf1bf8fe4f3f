"""Compact PNGs of matplotlib figures for the HTML report: drawn once, cropped, 256 colours.

:func:`compact_png` renders a figure with the Agg backend once, crops away its blank margin
(what ``savefig(bbox_inches="tight")`` gives, without laying the figure out and drawing it a
second time), and stores it as an indexed-colour PNG (Pillow's octree quantizer, 256 colours):
plots of lines, text and colour maps on white come out a third to a quarter of the size of
matplotlib's RGBA PNG, and look the same. Where the drawing touches the figure's edge (something
may lie beyond it: a legend below its axes), the figure is saved with ``bbox_inches="tight"``
instead, which grows the canvas to hold it, then quantized.
"""

from __future__ import annotations

import io

import numpy as np

from . import canvas

__all__ = ["DPI", "compact_png"]

#: The report figures' resolution [dots per inch]: a 12.6-inch-wide figure is 1260 px, about the
#: report's text width (1100 px) on a standard screen.
DPI = 100
_PAD = 0.1  # [in] around the drawing, as savefig's default pad_inches


def _ink(rgba: np.ndarray, background: np.ndarray) -> np.ndarray:
    """``(H, W)``: the pixels of ``rgba`` ``(H, W, 4)`` whose colour is not ``background`` (alpha ignored).

    Each pixel's four bytes compared as one 32-bit word with the alpha byte masked off: what
    ``np.any(rgba[..., :3] != background, axis=2)`` says, some thirty times faster.
    """
    words = np.ascontiguousarray(rgba).view(np.uint32)[..., 0]
    colour = np.array([255, 255, 255, 0], dtype=np.uint8).view(np.uint32)[0]  # the RGB bytes, in place
    target = np.r_[np.asarray(background, dtype=np.uint8), np.uint8(0)].view(np.uint32)[0]
    return (words & colour) != target


def _crop(rgba: np.ndarray, background: np.ndarray, pad: int) -> np.ndarray | None:
    """``rgba``'s colours cropped to its drawing plus ``pad`` pixels; ``None`` where it meets an edge."""
    ink = _ink(rgba, background)
    rgb = rgba[..., :3]
    if ink[0].any() or ink[-1].any() or ink[:, 0].any() or ink[:, -1].any():
        return None
    rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
    if not len(rows):  # nothing drawn
        return rgb
    top, bottom = max(0, rows[0] - pad), min(rgb.shape[0], rows[-1] + 1 + pad)
    left, right = max(0, cols[0] - pad), min(rgb.shape[1], cols[-1] + 1 + pad)
    return rgb[top:bottom, left:right]


def compact_png(fig, dpi: int = DPI) -> bytes:
    """The figure as an indexed-colour PNG, cropped to its drawing (module docstring); closes it."""
    from PIL import Image

    try:
        fig.set_dpi(dpi)
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        background = np.round(255 * np.asarray(fig.get_facecolor()[:3])).astype(np.uint8)
        cropped = _crop(rgba, background, round(_PAD * dpi))
        if cropped is None:  # the drawing may go on beyond the canvas: let savefig grow it
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight", pad_inches=_PAD)
            image = Image.open(buf).convert("RGB")
        else:
            image = Image.fromarray(np.ascontiguousarray(cropped))
    finally:
        canvas.close(fig)
    out = io.BytesIO()
    image.quantize(colors=256, method=Image.Quantize.FASTOCTREE).save(out, format="PNG")
    return out.getvalue()
