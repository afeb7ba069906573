"""Flyable path geometry (pure): turn limits, lines, arcs, clothoids and the paths they chain."""
