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
on ArduPlane SITL (``Airframe.eas2tas_exponent``, :data:`clotho_mission.mavlink.sim_autopilot.
SITL_EAS2TAS_EXPONENT`: SITL flies EAS2TAS faster than its own TAS, measured on its holds; and
ArduPlane's altitude-scaled loiter radius; the default airframe here is uncalibrated). Airspeeds are true airspeeds;
mission DO_CHANGE_SPEED values go through an ``eas_to_tas`` callable (the identity by default;
:func:`clotho_mission.mission.airspeed.eas_to_tas` for ArduPlane's EAS).
"""
