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
