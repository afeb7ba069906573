"""Seeded synthetic fleets: scenarios generated for benchmarks and scale runs.

Pure: a generator takes a seed and sizes and returns a
:class:`~clotho_mission.scenario.model.Scenario` (nothing is written; the bench and CLI faces write
files). The same seed always gives the same fleet. It stands above geometry, whose turn-limit
formulas (paper eqs. 3 and 4) give the fleets' airframes (:mod:`.airframe`).
"""
