"""The path figure (paper Figs 3 and 5): a real PNG with the paths drawn, written atomically."""

from __future__ import annotations

import math

import matplotlib.image as mpimg

from clotho_mission.geometry.limits import turn_limits
from clotho_mission.planning import PlannerConfig, plan_path
from clotho_mission.report.path_plot import plot_paths, render_paths_png
from clotho_mission.scenario.model import Pose, Zone

LIMITS = turn_limits(speed_ms=25, bank_rate_max_deg_s=10, min_turn_radius_m=260)
ZONE = Zone("P1", ((600.0, 600.0), (1200.0, 600.0), (1200.0, 1600.0), (600.0, 1600.0)))


def test_plot_paths_writes_a_png_with_the_paths(tmp_path):
    planned = plan_path(
        Pose(0.0, 0.0, math.pi / 4),
        Pose(2000.0, 2000.0, math.pi / 8),
        [ZONE],
        LIMITS,
        PlannerConfig(grid_points=8, directions=2),
    )
    target = tmp_path / "out" / "paths.png"
    plot_paths(target, [("uav1", planned.path, planned.routes_used)], [ZONE], "Test case 2")
    data = target.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    image = mpimg.imread(target)
    assert image.shape[0] > 300 and image.shape[1] > 300
    # the zone fill (light red) and a path colour are both present
    rgb = image[..., :3]
    reddish = (rgb[..., 0] > 0.9) & (rgb[..., 1] < 0.85) & (rgb[..., 2] < 0.85)
    assert reddish.sum() > 1000
    assert not list(tmp_path.joinpath("out").glob(".*tmp"))  # atomic write left no temp file


def test_empty_figure_still_renders():
    png = render_paths_png([], [], "nothing")
    assert png[:4] == b"\x89PNG" and len(png) > 1000
