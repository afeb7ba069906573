"""A simulated fixed-wing vehicle: kinematic, deterministic for a seed, vectorised over runs.

Pure (no files, sockets, clocks or printing). State is arrays of shape ``(runs,)``; one
:func:`~clotho_mission.sim.vehicle.step` advances every run by one navigation tick, so many
Monte-Carlo runs (and several vehicles, each run flying its own mission) advance together.

- :mod:`.airframe` the aircraft's parameters (ArduPlane's names where they exist) and the
  airspeed response (command delay, TECS-like demand ramp, first-order lag);
- :mod:`.wind` wind per altitude band plus seeded gusts;
- :mod:`.guidance` L1 lateral guidance for waypoint legs and loiters (after ArduPlane's
  AP_L1_Control, written anew);
- :mod:`.executor` the mission executor for the project's items (waypoints with acceptance
  radius and finish line, loiters, DO_CHANGE_SPEED, a release by setting the current item, RTL);
- :mod:`.vehicle` the state and the step.
"""
