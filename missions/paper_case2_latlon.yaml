# Paper test case 2 (Table 3) written the geographic way: positions as WGS84 lat/lon and the
# obstacle in a GeoJSON file (RFC 7946, [lon, lat]). It is the same scenario as paper_case2.yaml:
# the points are that file's east/north metres converted at the same origin (to 1e-10 degree).
version: 1
name: Paper test case 2 (lat/lon, GeoJSON zone)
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
    start: {lat: 41.1155, lon: 14.1781}
    start_heading: 45
    goal: {lat: 41.1335062768, lon: 14.2019192072}
    goal_heading: 67.5
    altitude: 100
no_fly_zones:
  - geojson: zones_example.geojson
mission: {autopilot: ardupilot, end: loiter}
