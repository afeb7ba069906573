"""A figure as PNG bytes, cropped to what it draws, with one draw instead of two.

``savefig(bbox_inches="tight")`` draws the whole figure once (its output discarded) to find the
bounding box, then again into the PNG: for the ``plan`` command's four plots that first draw was a
quarter of their CPU (0.25 of 1.05 s, zone field 1), on the critical path of the command. Asking
the figure for its tight bounding box directly lays out only the text and the artists' extents;
the pixels are the same (checked on the four plots of ``plan``: identical RGBA arrays).
"""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")

from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

#: matplotlib's savefig.pad_inches default: the margin kept around the tight box
PAD_INCHES = 0.1


def tight_png(fig: Figure, dpi: float | None = None) -> bytes:
    """``fig`` as PNG bytes at ``dpi`` (the figure's own if None), cropped to its tight bounding
    box plus :data:`PAD_INCHES`, as ``savefig(bbox_inches="tight")`` crops it."""
    if dpi is not None:
        fig.set_dpi(dpi)  # the text extents are measured at the resolution drawn
    renderer = FigureCanvasAgg(fig).get_renderer()
    box = fig.get_tightbbox(renderer).padded(PAD_INCHES)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=fig.dpi, bbox_inches=box)
    return buffer.getvalue()
