# Demo fleet: the paper's test case 3 (three aircraft, two no-fly zones) on loopback.
#   clotho-mission upload --fleet missions/demo_fleet.yaml --dry-run     # what would be sent
#   clotho-mission upload --fleet missions/demo_fleet.yaml --simulate    # simulated vehicles, no hardware
# Without --simulate the connections below expect three vehicles on loopback UDP (e.g. ArduPlane
# SITL instances forwarded by MAVProxy with --out udpin:127.0.0.1:1455N), system ids 1..3.
scenario: paper_case3.yaml
vehicles:
  uav1: {connection: "udpout:127.0.0.1:14551", sysid: 1, autopilot: ardupilot}
  uav2: {connection: "udpout:127.0.0.1:14552", sysid: 2, autopilot: ardupilot}
  uav3: {connection: "udpout:127.0.0.1:14553", sysid: 3, autopilot: ardupilot}
link: {timeout_s: 1.5, retries: 5}
