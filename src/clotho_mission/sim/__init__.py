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
- :mod:`.vehicle` the state and the step;
- :mod:`.fleet_flight` a fleet's missions flown from A at t = 0, with or without time-keeping
  (:mod:`clotho_mission.control`), and the figures of issue 9 (arrival error, closest pair);
- :mod:`.flown` what a flight flew against its plan (A passages, arrivals, the closest pair).

On loopback MAVLink it is :mod:`clotho_mission.mavlink.sim_flight`'s flying ArduPlane, calibrated
on ArduPlane SITL (``Airframe.airspeed_scale``, :data:`clotho_mission.mavlink.sim_autopilot.
SITL_AIRSPEED_SCALE`: case 3's A-to-B times within -0.17..+0.08 s of 6 SITL flights in wind;
the default airframe here is uncalibrated, scale 1). Airspeeds are true airspeeds;
mission DO_CHANGE_SPEED values go through an ``eas_to_tas`` callable (the identity by default;
:func:`clotho_mission.mission.airspeed.eas_to_tas` for ArduPlane's EAS).
"""
