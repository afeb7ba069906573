"""report.png.tight_png: the pixels of matplotlib's own ``savefig(bbox_inches="tight")``, drawn once."""

from __future__ import annotations

import io

import numpy as np
from matplotlib.figure import Figure
from PIL import Image

from clotho_mission.report.png import tight_png


def _figure() -> Figure:
    # the hard parts of the plan's plots: a legend outside the axes, a title, equal aspect
    fig = Figure(figsize=(6.0, 4.0), dpi=100)
    ax = fig.add_subplot()
    t = np.linspace(0.0, 100.0, 500)
    for k in range(6):
        ax.plot(t, np.sin(t / (5 + k)) * 100 + 40 * k, label=f"uav{k + 1}: {2800.5 + k:.1f} m")
    ax.axhline(20.0, ls="--", color="red", label="R_safe = 20 m")
    ax.set_title("Mutual distances during flight")
    ax.set_xlabel("time (s)")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return fig


def _pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)))


def test_tight_png_gives_the_pixels_of_savefig_tight() -> None:
    for dpi in (None, 120):
        buffer = io.BytesIO()
        reference = _figure()
        reference.savefig(buffer, format="png", dpi=dpi or reference.dpi, bbox_inches="tight")
        ours = _pixels(tight_png(_figure(), dpi=dpi))
        theirs = _pixels(buffer.getvalue())
        assert ours.shape == theirs.shape
        assert np.array_equal(ours, theirs)


def test_the_legend_outside_the_axes_is_not_cropped() -> None:
    # the crop reaches past the axes to the right: wider than the same figure without the legend
    with_legend = _pixels(tight_png(_figure()))
    bare = _figure()
    bare.axes[0].get_legend().remove()
    assert with_legend.shape[1] > _pixels(tight_png(bare)).shape[1] + 50
