# Every key a scenario file may have, with its unit, its default and what it does.
# (tests/test_scenario_loader.py loads this file and checks that it names every key the schema knows.)
#
# Positions are {lat: .., lon: ..} (WGS84 degrees) or {east: .., north: ..} (metres in the
# scenario's East-North-Up frame, from `origin`). Headings are compass degrees in [0, 360):
# 0 = north, 90 = east, clockwise (the paper's psi = pi/4 is 45, pi/8 is 67.5).
version: 1                        # required; the only format version there is
name: Reference scenario          # default: the file name without .yaml
origin: {lat: 41.1155, lon: 14.1781, alt: 50}
                                  # the ENU origin; alt in m (default 0). Optional when every position
                                  # is lat/lon: then the centroid of the start points, alt 0.
aircraft:                         # defaults for every vehicle; a vehicle's own `aircraft:` overrides
                                  # them key by key (speed and accel too: `speed: {max: 30}` keeps min
                                  # and cruise). Give min_turn_radius OR bank_max_deg, not both.
  min_turn_radius: 260            # m; kappa_max = 1 / R (paper eq. 3 gives the bank at speed.max)
  bank_rate_max_deg_s: 10         # deg/s, roll rate: sigma_max = g phi_dot sec^2(phi) / v^3 (per metre)
  speed: {min: 5, max: 25, cruise: 18}   # m/s, min > 0, min <= cruise <= max; limits use speed.max
  accel: {min: -0.35, max: 0.9}   # m/s^2, min < 0 < max; ArduPlane's TECS flies about 0.5 CLMB_MAX g / v
                                  # up and 0.5 SINK_MIN g / v down (0.98 / 0.39 at 25 m/s, defaults)
planner:
  grid_points: 16                 # the paper's m (default 16)
  directions: 6                   # the paper's n, spread over 180 deg (default 6)
  margin: 0                       # m, every zone is grown by this much (default 0)
  corner_routes: true             # extra routes through zone corners and near A and B (default true)
  tangent_routes: true            # common tangents of the start, goal and zone-corner turning circles (default true)
  refine: true                    # shorten the graph's best path locally afterwards (default true)
deconfliction:
  safety_distance: 20             # m, R_safe (default 20)
  priority: [uav1, uav2]          # highest first; default and remainder: the order of `vehicles`
  arrival: simultaneous           # simultaneous (default: common arrival, as the paper) | cruise
  altitude_layers: [100, 130]     # m above home, offered as a fallback when speed cannot separate
  time_limit_s: 10                # s, solver time limit per aircraft (default 10)
  start_tolerance_s: 2            # s, start-time error between aircraft the plan must survive (default 2; 0 = exact timing, as the paper)
  speed_headroom_ms: 0            # m/s kept free at each end of the speed range for the time-keeper (unset: 0 in still air, as the paper; in a `wind:` 1, else 0.5, else 0 m/s, the most the fleet can be deconflicted with)
mission:                          # how missions are written; a vehicle's own `mission:` overrides any
                                  # key (merged key by key with these)
  autopilot: ardupilot            # ardupilot (default) | px4
  start: hold                     # hold (default: loiter upstream of A until released) | immediate
  end: land                       # loiter (default: loiter at B) | rtl | land (needs `land:`)
  land:
    point: {east: -600, north: -600}   # touchdown
    heading: 45                   # compass degrees, the approach direction
  takeoff: {pitch_deg: 15, altitude: 50}   # optional NAV_TAKEOFF: climb pitch (0, 45] deg, m above home
  max_deviation: 3                # m, legs stay this close to the planned curve (default 3)
  speed_step: 0.5                 # m/s, smaller speed changes are not commanded (default 0.5)
  max_items: 300                  # mission item budget per vehicle (default 300)
  loiter_radius: 320              # m, hold and end loiters; >= min_turn_radius (default 1.2 x it, >= 80)
  hold_distance: 960              # m, the hold loiter's centre is this far before A (default 3 x loiter_radius, >= 400)
site:                             # optional: the site's weather
  temperature_c: 15               # deg C in [-60, 60], at the origin's elevation (default: ISA there);
                                  # turns planned true airspeed into the autopilot's equivalent airspeed
wind:                             # optional (default: still air). One wind at every altitude:
                                  #   wind: {speed: 6, from_deg: 270}
                                  # or, as here, bands from the ground up, altitudes in m above home:
  - {below_m: 150, speed: 5, from_deg: 250}   # below 150 m; below_m ascending, one per band but the last
  - {speed: 8, from_deg: 270}     # from 150 m up (the last band has no below_m)
                                  # speed in m/s >= 0, below the speed.max of every aircraft that flies
                                  # through the band; from_deg: compass degrees in [0, 360) the wind
                                  # blows FROM (270: a west wind, the air moves east)
                                  # Planning uses it (README "Planning in a known wind"): turn limits at
                                  # the top ground speed speed.max + wind, the schedule in ground speed
                                  # within what the airspeed range reaches on every heading of the path,
                                  # DO_CHANGE_SPEED airspeeds from the wind triangle; a wind that leaves
                                  # a path no ground speed is an error. Absent or 0 m/s: still air.
                                  # Holds fly at least 1.5 x the strongest wind (true airspeed), the
                                  # release then slowing the run-in to the first stretch's speed
                                  # (README "Holds in a strong wind"); beyond 2/3 of speed.max: an error.
vehicles:                         # required, at least one
  - id: uav1                      # letters, digits, '_', '-', '.': it names the output files
    start: {east: 0, north: 0}    # A
    start_heading: 45             # compass degrees at A
    goal: {east: 2000, north: 2000}   # B
    goal_heading: 67.5            # compass degrees at B
    altitude: 100                 # m above home
  - id: uav2
    start: {lat: 41.1182, lon: 14.1781}
    start_heading: 45
    goal: {lat: 41.1335, lon: 14.1995}
    goal_heading: 67.5
    altitude: 130
    aircraft: {speed: {max: 28}}  # overrides, merged with the defaults above
    mission: {end: rtl}           # overrides, merged with `mission:` above
no_fly_zones:
  - id: Z1                        # default: zone<N>
    polygon:                      # >= 3 vertices, edges must not cross; open or closed ring
      - {east: 2400, north: 0}
      - {east: 3000, north: 0}
      - {east: 3000, north: 800}
      - {east: 2400, north: 800}
    holes:                        # optional rings cut out of the zone
      - [{east: 2600, north: 200}, {east: 2800, north: 200}, {east: 2800, north: 400}]
  - geojson: zones_example.geojson   # every Polygon / MultiPolygon feature becomes a zone; [lon, lat]
                                     # order (RFC 7946); ids from a feature's properties.id / .name /
                                     # id, else <file>#<index>; path relative to this file
