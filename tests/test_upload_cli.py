"""`clotho-mission upload`: exit status, table, --json, --dry-run, --simulate, bad fleet files."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from clotho_mission.cli.main import main
from clotho_mission.formats.waypoints import write_waypoints
from clotho_mission.mavlink.sim import SimulatedFleet
from test_fleet_runner import make_mission, same_mission

REPO = Path(__file__).resolve().parents[1]


def home(i: int) -> list[float]:
    """The home of the i-th vehicle's mission written by write_fleet (its item 0)."""
    first = make_mission(3, 41.0 + i)[0]
    return [first.lat_deg, first.lon_deg, first.z]


def write_fleet(folder: Path, vehicles: dict[str, tuple[str, int]], *, points: int = 30) -> Path:
    """A fleet file whose vehicles each have their own .waypoints mission."""
    lines = ["vehicles:"]
    for i, (name, (connection, sysid)) in enumerate(vehicles.items()):
        write_waypoints(folder / f"{name}.waypoints", make_mission(points + i, 41.0 + i))
        lines.append(
            f"  {name}: {{connection: '{connection}', sysid: {sysid}, mission: {name}.waypoints}}"
        )
    lines.append("link: {timeout_s: 0.3, retries: 3}")
    path = folder / "fleet.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_bad_fleet_file_exits_2_with_messages_and_no_traceback(tmp_path):
    path = tmp_path / "fleet.yaml"
    path.write_text(
        textwrap.dedent(
            """
            vehicles:
              uav1: {connection: "tcp:127.0.0.1:5760", sysid: 300, mision: a.plan}
            """
        )
    )
    done = subprocess.run(
        [sys.executable, "-m", "clotho_mission", "upload", "--fleet", str(path)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=dict(os.environ, COLUMNS="200"),
        timeout=60,
    )
    assert done.returncode == 2
    assert "Traceback" not in done.stderr + done.stdout
    assert done.stderr.startswith(
        f"error: {path}: vehicles.uav1.sysid: expected an integer in [1, 255]"
    )
    assert 'vehicles.uav1.mision: unknown key "mision"; did you mean "mission"?' in done.stderr


def test_dry_run_shows_what_would_be_sent_and_opens_no_link(tmp_path, capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as listener:
        listener.bind(("127.0.0.1", 0))
        listener.setblocking(False)
        port = listener.getsockname()[1]
        path = write_fleet(
            tmp_path,
            {"uav1": (f"udpout:127.0.0.1:{port}", 1), "uav2": (f"udpout:127.0.0.1:{port}", 2)},
        )
        status = main(["upload", "--fleet", str(path), "--dry-run", "--json"])
        with pytest.raises(BlockingIOError):
            listener.recv(1024)  # not one datagram went out
    assert status == 0
    report = json.loads(capsys.readouterr().out)
    assert report["dry_run"] is True
    assert [(v["id"], v["items"], v["sysid"]) for v in report["vehicles"]] == [
        ("uav1", 30, 1),
        ("uav2", 31, 2),
    ]
    assert report["vehicles"][0]["first"].startswith("#0 NAV_WAYPOINT 41.0000000,14.1781000")
    assert report["vehicles"][1]["last"].startswith("#30 NAV_WAYPOINT")


def test_upload_exit_status_and_table_with_one_dead_vehicle(tmp_path, capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as placeholder:
        placeholder.bind(("127.0.0.1", 0))
        dead = placeholder.getsockname()[1]
    with SimulatedFleet.start(sysids=[1, 2], homes={1: home(0), 2: home(2)}) as sim:
        a, b = sim.vehicles
        path = write_fleet(
            tmp_path,
            {
                "uav1": (a.connection, 1),
                "ghost": (f"udpout:127.0.0.1:{dead}", 5),
                "uav2": (b.connection, 2),
            },
        )
        status = main(["upload", "--fleet", str(path)])
        stored = [v.stored_mission() for v in sim.vehicles]
    out, err = capsys.readouterr()
    assert status == 1
    rows = {line.split()[1]: line for line in out.splitlines() if line.startswith("│")}
    assert "yes" in rows["uav1"] and "yes" in rows["uav2"]
    assert "NO" in rows["ghost"] and "no heartbeat from system 5" in rows["ghost"]
    assert "not verified: ghost" in err
    assert same_mission(stored[0], make_mission(30, 41.0))
    assert same_mission(stored[1], make_mission(32, 43.0))


def test_upload_json_reports_every_vehicle(tmp_path, capsys):
    with SimulatedFleet.start(sysids=[3, 4], homes={3: home(0), 4: home(1)}) as sim:
        path = write_fleet(
            tmp_path, {f"uav{v.sysid}": (v.connection, v.sysid) for v in sim.vehicles}
        )
        status = main(["upload", "--fleet", str(path), "--json"])
    report = json.loads(capsys.readouterr().out)
    assert status == 0
    assert [(v["id"], v["items"], v["verified"], v["error"]) for v in report["vehicles"]] == [
        ("uav3", 30, True, None),
        ("uav4", 31, True, None),
    ]


def test_simulate_runs_the_whole_chain_on_loopback(tmp_path, capsys):
    # the connections are placeholders: --simulate points every vehicle at a simulated one
    path = write_fleet(
        tmp_path, {"uav1": ("tcp:10.0.0.1:5760", 1), "uav2": ("tcp:10.0.0.2:5760", 2)}
    )
    status = main(["upload", "--fleet", str(path), "--simulate", "--json"])
    report = json.loads(capsys.readouterr().out)
    assert status == 0
    assert all(
        v["verified"] and v["connection"].startswith("udpout:127.0.0.1:")
        for v in report["vehicles"]
    )
