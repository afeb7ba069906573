"""Scenarios: the user's input file and the frozen values every later stage reads.

- :mod:`clotho_mission.scenario.model`: the values (ENU metres, radians); pure, no I/O.
- :mod:`clotho_mission.scenario.loader`: ``load_scenario(path) -> Scenario``, the file edge.
- :mod:`clotho_mission.scenario.schema`: the file's pydantic schema.

Nothing is imported here, so that importing the model stays free of YAML, pydantic and shapely.
"""
