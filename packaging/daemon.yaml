# /etc/clotho-mission/daemon.yaml: one vehicle beside this companion computer (README: "Deploying the daemon")
vehicle: {id: uav1, connection: "/dev/ttyAMA0,921600", sysid: 1, autopilot: ardupilot}
inbox: /var/lib/clotho-mission/inbox            # drop (rename in) a fleet_plan.json here
state: /var/lib/clotho-mission/state.json       # written atomically; a restart resumes from it
api: {bind: 127.0.0.1, port: 8765, token_file: /etc/clotho-mission/token}
log: /var/log/clotho-mission/commands.jsonl     # every command sent, one JSON line each
time_keeping: {enabled: true, period_s: 1.0}
# one fleet clock with the other vehicles' daemons (their autopilots' sysids), over MAVLink:
# time_keeping: {enabled: true, period_s: 1.0, shared_clock: {enabled: true, peers: [2, 3], timeout_s: 5}}
release: {mode: timed}                          # the vehicle passes its start point A at T0
clock: {max_offset_s: 0.25}                     # start refused if GPS time and host clock differ more
