"""Monte-Carlo robustness of a fleet plan: seeded error draws, vectorised flights, statistics.

Pure (no files, processes, clocks or printing); the engines that spread the runs over processes
or a cluster, and the command line, live at the edge (:mod:`clotho_mission.engine`,
``clotho-mission robustness``).

- :mod:`.noise` counter-based random numbers: every draw is a function of (run seed, stream,
  counter) only, so a run replays bit for bit whichever batch, process or node flies it;
- :mod:`.model` the error model (a frozen dataclass: start-time errors, wind, gusts, airspeed
  tracking, navigation error) and its per-run draws;
- :mod:`.fleet` a fleet plan compiled to arrays (missions, planned paths and schedules of every
  vehicle side by side) for the vectorised flight;
- :mod:`.flight` many runs of the whole fleet flown at once in the simulated vehicle
  (:mod:`clotho_mission.sim`), with or without time-keeping (:mod:`clotho_mission.control`);
- :mod:`.stats` the figures: P(any pair < R_safe) with its Clopper-Pearson interval, closest
  approach and arrival error per pair and vehicle, the worst runs.
"""
