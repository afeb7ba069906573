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
  accel: {min: -10, max: 10}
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
