# Paper test case 3 (Blasi et al., Electronics 2023, 12, 2204, Table 4): three aircraft, two obstacles.
# Table 4 cuts obstacle P2 off after its first two corners, (0,1600) and (800,1600). We complete it as
# the 800 m x 800 m square (0,1600), (800,1600), (800,2400), (0,2400): north-west of the scene, clear
# of every start and goal, as the paper's Fig. 6a suggests.
# The roll rate (10 deg/s) and the cruise speed (18 m/s) are our choice; the rest is Table 4.
# Departures psi = pi/4 (compass 45 deg), arrivals psi = pi/8 (compass 67.5 deg).
# Priority as in the paper: uav1 leads, the others follow in numerical order.
version: 1
name: Paper test case 3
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
deconfliction:
  safety_distance: 20
  priority: [uav1, uav2, uav3]
  arrival: simultaneous
vehicles:
  - id: uav1
    start: {east: 0, north: 0}
    start_heading: 45
    goal: {east: 2000, north: 1600}
    goal_heading: 67.5
    altitude: 100
  - id: uav2
    start: {east: 0, north: 300}
    start_heading: 45
    goal: {east: 2000, north: 2000}
    goal_heading: 67.5
    altitude: 100
  - id: uav3
    start: {east: 0, north: 600}
    start_heading: 45
    goal: {east: 2000, north: 1800}
    goal_heading: 67.5
    altitude: 100
no_fly_zones:
  - id: P1
    polygon:
      - {east: 1000, north: 0}
      - {east: 1500, north: 0}
      - {east: 1500, north: 1000}
      - {east: 1000, north: 1000}
  - id: P2
    polygon:
      - {east: 0, north: 1600}
      - {east: 800, north: 1600}
      - {east: 800, north: 2400}   # our completion (the table stops at the corner above)
      - {east: 0, north: 2400}     # our completion
mission: {autopilot: ardupilot, start: hold, end: loiter}
