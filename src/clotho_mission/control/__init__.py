"""Closed-loop time-keeping, the pure core (issue 9): where each aircraft is along its planned
path, how far off its schedule, which airspeed to command, and the fleet's shared clock.

Sits after ``mission`` in the pipeline (imports geo, geometry, timing and mission only). No I/O,
no clock: time and measurements come in as arguments, commands go out as values.

- :mod:`.progress` arc length along the planned path from a position (windowed search, so loops
  and crossings of the path do not confuse it) and the schedule error;
- :mod:`.speed_law` the airspeed controller: feed-forward of the planned speed corrected for
  the wind, PI on the along-track error, saturation, rate limit, anti-windup, a deadband;
- :mod:`.fleet_clock` one schedule clock for the fleet whose rate slows or hastens every vehicle
  together when one cannot keep the schedule inside its airspeed range;
- :mod:`.clock_share` that clock shared between daemons over MAVLink: the V2_EXTENSION payload,
  the peer table, one leader by lowest system id.
"""
