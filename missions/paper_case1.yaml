# Paper test case 1 (Blasi et al., Electronics 2023, 12, 2204, Table 1): one aircraft, no obstacles.
# The paper gives only the geometry and the 260 m minimum turn radius; the roll rate (10 deg/s), the
# speeds (5..25 m/s, cruise 18 m/s) are our choice; the accelerations are what ArduPlane flies (below;
# the paper's Table 4 allows +-10 m/s^2). Geo-referenced in Campania, where the paper's authors work.
# The paper's psi = pi/4 is compass 45 deg, psi = pi/8 is compass 67.5 deg.
version: 1
name: Paper test case 1
origin: {lat: 41.1155, lon: 14.1781, alt: 50}
aircraft:
  min_turn_radius: 260
  bank_rate_max_deg_s: 10
  speed: {min: 5, max: 25, cruise: 18}
  # What ArduPlane flies (libraries/AP_TECS/AP_TECS.cpp _update_speed_demand): the airspeed demand
  # changes at most 0.5 * TECS_CLMB_MAX * g / v up and 0.5 * TECS_SINK_MIN * g / v down (defaults
  # 5 and 2 m/s): 0.98 / 0.39 m/s^2 at speed.max (25 m/s), 1.36 / 0.54 at cruise. The bounds hold
  # at every speed of the range, with a little margin (the paper's +-10 m/s^2 is not flyable).
  accel: {min: -0.35, max: 0.9}
planner: {grid_points: 16, directions: 6, margin: 0}
vehicles:
  - id: uav1
    start: {east: 0, north: 0}
    start_heading: 45
    goal: {east: 2000, north: 2000}
    goal_heading: 67.5
    altitude: 100
mission: {autopilot: ardupilot, end: loiter}
