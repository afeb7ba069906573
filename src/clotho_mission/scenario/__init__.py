"""Scenarios: the user's input file and the frozen values every later stage reads.

- :mod:`~clotho_mission.scenario.model`: the values (ENU metres, radians, wind); pure, no I/O.
- :mod:`~clotho_mission.scenario.loader`: ``load_scenario(path) -> Scenario``, the thin reader.
- :mod:`~clotho_mission.scenario.schema` and :mod:`~clotho_mission.scenario.fields`: the file's
  pydantic schema, its single- and cross-key rules.
- :mod:`~clotho_mission.scenario.positions` (origin, projection), :mod:`~.zones` (no-fly zones,
  GeoJSON), :mod:`~.settings` (defaults and overrides to values), :mod:`~.checks` (rules across
  sections and geometry), :mod:`~.echo` (the scenario echoed into fleet_plan.json).
- :mod:`~clotho_mission.scenario.messages`, :mod:`~.problems`, :mod:`~.yaml_lines`: how a bad
  input is worded and collected, for every YAML file the tool reads (the fleet file too).

Nothing is imported here, so that importing the model stays free of YAML, pydantic and shapely.
"""
