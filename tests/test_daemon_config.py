"""daemon.yaml: bad input names the file, the key and what was expected; exit 2, no traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from clotho_mission.cli.main import main
from clotho_mission.daemon.config import DaemonConfigError, load_daemon_config
from daemon_support import TOKEN, write_config


def test_a_good_file_gives_absolute_paths_and_loopback_by_default(tmp_path: Path):
    config = load_daemon_config(write_config(tmp_path, "/dev/ttyAMA0,921600", 1))
    assert config.api.bind == "127.0.0.1" and config.api.loopback
    assert config.api.token == TOKEN and TOKEN not in repr(config.api)
    assert config.state == tmp_path.resolve() / "state" / "state.json"
    assert config.inbox.is_absolute() and config.log.is_absolute()
    assert config.release_mode == "timed" and config.max_offset_s == 0.25
    assert config.fleet().vehicles == (config.vehicle,)


def test_bad_daemon_file_exits_2_with_one_message_per_problem(tmp_path: Path, capsys):
    path = write_config(
        tmp_path,
        "serial-port",
        300,
        api={"port": 0, "token_file": "token"},
        release={"mode": "later"},
    )
    status = main(["daemon", "--config", str(path)])
    err = capsys.readouterr().err
    assert status == 2
    assert "Traceback" not in err
    name = str(path)
    assert f"{name}: vehicle.sysid: expected an integer in [1, 255], got 300 (line " in err
    assert f"{name}: api.port: expected an integer in [1, 65535], got 0 (line " in err
    assert f"{name}: release.mode: expected one of timed, simultaneous" in err
    assert f"{name}: vehicle.connection: expected a pymavlink connection string" in err


def test_a_missing_or_weak_token_is_refused(tmp_path: Path):
    path = write_config(tmp_path, "udpout:127.0.0.1:14550", 1)
    (tmp_path / "token").write_text("short\n")
    with pytest.raises(DaemonConfigError, match=r"api.token_file: expected a token of at least 16"):
        load_daemon_config(path)
    (tmp_path / "token").unlink()
    with pytest.raises(DaemonConfigError, match=r"api.token_file: expected an existing token file"):
        load_daemon_config(path)


def test_unknown_and_missing_keys_are_named(tmp_path: Path):
    path = tmp_path / "daemon.yaml"
    path.write_text("vehicle: {id: uav1, connection: 'udpout:127.0.0.1:1', sysid: 1}\nlgo: x\n")
    with pytest.raises(DaemonConfigError) as error:
        load_daemon_config(path)
    text = str(error.value)
    assert f"{path}: lgo:" in text
    for key in ("inbox", "state", "api", "log"):
        assert f"{path}: {key}: required key is missing" in text or f"{path}: {key}:" in text


def test_the_shared_clock_is_off_unless_asked_and_names_its_peers(tmp_path: Path):
    assert load_daemon_config(write_config(tmp_path, "udpout:127.0.0.1:9", 1)).shared_clock is None
    keeping = {"shared_clock": {"enabled": True, "peers": [2, 3]}}
    config = load_daemon_config(
        write_config(tmp_path, "udpout:127.0.0.1:9", 1, time_keeping=keeping)
    )
    assert config.shared_clock is not None
    assert config.shared_clock.peers == (2, 3) and config.shared_clock.timeout_s == 5.0


@pytest.mark.parametrize(
    ("time_keeping", "message"),
    [
        ({"shared_clock": {"enabled": True}}, "peers: expected the peers' vehicle system ids, got none"),
        ({"shared_clock": {"enabled": True, "peers": [2, 1]}}, "peers: expected the other vehicles' system ids, got this vehicle's 1"),
        ({"shared_clock": {"enabled": True, "peers": [2, 2]}}, "peers: expected each system id once, got [2, 2]"),
        ({"shared_clock": {"enabled": True, "peers": [2, 300]}}, "peers[1]: expected a system id in [1, 255], got 300"),
        ({"shared_clock": {"enabled": True, "peers": [2], "timeout_s": 1.0}}, "timeout_s: expected more than time_keeping.period_s (1 s), got 1"),
        ({"enabled": False, "shared_clock": {"enabled": True, "peers": [2]}}, "enabled: expected false while time_keeping.enabled is false"),
        ({"shared_clock": {"enabled": True, "peers": [2], "leader": 1}}, "shared_clock.leader:"),
    ],
)  # fmt: skip
def test_a_bad_shared_clock_names_the_key_and_exits_2(
    tmp_path: Path, capsys, time_keeping, message
):
    path = write_config(tmp_path, "udpout:127.0.0.1:9", 1, time_keeping=time_keeping)
    assert main(["daemon", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: time_keeping.shared_clock." in err and message in err, err
    assert "Traceback" not in err
