# A short scenario for the ArduPlane SITL flight test (sitl_tests/test_sitl_fleet_flight.py):
# three aircraft on about 2 km each whose straight routes cross near (950, 50) at the same
# altitude, so only the time deconfliction keeps them apart. Speeds sit inside ArduPlane's
# default AIRSPEED_MIN..AIRSPEED_MAX (10..30 m/s): a DO_CHANGE_SPEED outside is silently ignored.
# The minimum turn radius (120 m, also the hold radius) is well above what the SITL plane turns (about 25 m at 65 deg
# bank), so the clothoid turns are flyable by its L1 controller.
version: 1
name: SITL crossing
origin: {lat: 41.1155, lon: 14.1781, alt: 50}
aircraft:
  min_turn_radius: 120
  bank_rate_max_deg_s: 15
  speed: {min: 15, max: 26, cruise: 20}
  accel: {min: -1.5, max: 1.5}
planner: {grid_points: 8, directions: 4, margin: 0}
deconfliction:
  safety_distance: 60
  priority: [uav1, uav2, uav3]
  arrival: simultaneous
vehicles:
  - id: uav1
    start: {east: 0, north: 0}
    start_heading: 90
    goal: {east: 2000, north: 0}
    goal_heading: 90
    altitude: 100
  - id: uav2
    start: {east: 1000, north: -1000}
    start_heading: 0
    goal: {east: 1000, north: 1000}
    goal_heading: 0
    altitude: 100
  - id: uav3
    start: {east: 200, north: -700}
    start_heading: 45
    goal: {east: 1700, north: 800}
    goal_heading: 45
    altitude: 100
mission:
  autopilot: ardupilot
  start: hold
  end: loiter
  takeoff: {pitch_deg: 12, altitude: 50}
  loiter_radius: 120
  hold_distance: 400
