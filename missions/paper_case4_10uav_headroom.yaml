# paper_case4_10uav.yaml with 2 m/s of speed headroom for the time-keeper (deconfliction.
# speed_headroom_ms): the schedule uses ground speeds 12.5..23 m/s of the 10.5..25 m/s range. Without
# it the deconfliction slows seven of the ten aircraft to the range's floor (10.5 m/s) for 12-26 s
# each while they cross in the corridor (uav10 also at the top speed for 29 s after); there the
# time-keeping has no authority left, and in the Monte-Carlo flights about half the still-air runs
# lose R_safe (README, "Robustness"). Otherwise the same scenario as paper_case4_10uav.yaml.
# A fleet of ten aircraft in the spirit of the paper's test case 4 (Blasi et al., Electronics 2023,
# 12, 2204, Table 6). The obstacles are Table 6's: P1 (1000..1500 x 0..1000) and P2 (1000..1500 x
# 1400..2000), leaving a 400 m corridor at north 1000..1400 between them. The paper gives no starts and
# goals; ours line up on the west edge (north 390..2010, every 180 m) and fly east to the east edge
# in reverse order (the northernmost start goes to the southernmost goal), so every straight line
# from start to goal runs through the corridor and the paths cross each other inside it.
# The roll rate (10 deg/s) and the cruise speed (18 m/s) are our choice; the rest is Table 6.
# All at 100 m, as in the paper; add `deconfliction.altitude_layers` to allow layered fallbacks.
version: 1
name: Ten aircraft through a corridor (paper test case 4), speed headroom 2 m/s
origin: {lat: 41.1155, lon: 14.1781, alt: 50}
aircraft:
  min_turn_radius: 260
  bank_rate_max_deg_s: 10
  # min 10.5 m/s true airspeed: ArduPlane's AIRSPEED_MIN (10 m/s, equivalent airspeed) is 10.07 m/s
  # TAS at this site; `upload` refuses a DO_CHANGE_SPEED below the vehicle's range (flown in SITL)
  speed: {min: 10.5, max: 25, cruise: 18}
  # What ArduPlane flies (libraries/AP_TECS/AP_TECS.cpp _update_speed_demand): the airspeed demand
  # changes at most 0.5 * TECS_CLMB_MAX * g / v up and 0.5 * TECS_SINK_MIN * g / v down (defaults
  # 5 and 2 m/s): 0.98 / 0.39 m/s^2 at speed.max (25 m/s), 1.36 / 0.54 at cruise. The bounds hold
  # at every speed of the range, with a little margin (the paper's +-10 m/s^2 is not flyable).
  accel: {min: -0.35, max: 0.9}
planner: {grid_points: 16, directions: 6, margin: 0}
deconfliction:
  safety_distance: 20
  arrival: simultaneous
  speed_headroom_ms: 2
vehicles:
  - id: uav1
    start: {east: 0, north: 390}
    start_heading: 90
    goal: {east: 2600, north: 2010}
    goal_heading: 90
    altitude: 100
  - id: uav2
    start: {east: 0, north: 570}
    start_heading: 90
    goal: {east: 2600, north: 1830}
    goal_heading: 90
    altitude: 100
  - id: uav3
    start: {east: 0, north: 750}
    start_heading: 90
    goal: {east: 2600, north: 1650}
    goal_heading: 90
    altitude: 100
  - id: uav4
    start: {east: 0, north: 930}
    start_heading: 90
    goal: {east: 2600, north: 1470}
    goal_heading: 90
    altitude: 100
  - id: uav5
    start: {east: 0, north: 1110}
    start_heading: 90
    goal: {east: 2600, north: 1290}
    goal_heading: 90
    altitude: 100
  - id: uav6
    start: {east: 0, north: 1290}
    start_heading: 90
    goal: {east: 2600, north: 1110}
    goal_heading: 90
    altitude: 100
  - id: uav7
    start: {east: 0, north: 1470}
    start_heading: 90
    goal: {east: 2600, north: 930}
    goal_heading: 90
    altitude: 100
  - id: uav8
    start: {east: 0, north: 1650}
    start_heading: 90
    goal: {east: 2600, north: 750}
    goal_heading: 90
    altitude: 100
  - id: uav9
    start: {east: 0, north: 1830}
    start_heading: 90
    goal: {east: 2600, north: 570}
    goal_heading: 90
    altitude: 100
  - id: uav10
    start: {east: 0, north: 2010}
    start_heading: 90
    goal: {east: 2600, north: 390}
    goal_heading: 90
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
      - {east: 1000, north: 1400}
      - {east: 1500, north: 1400}
      - {east: 1500, north: 2000}
      - {east: 1000, north: 2000}
mission: {autopilot: ardupilot, start: hold, end: loiter}
