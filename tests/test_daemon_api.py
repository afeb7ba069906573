"""The daemon's HTTP API: the token on every request, loopback unless told otherwise; the inbox."""

from __future__ import annotations

import dataclasses
import json
import logging
import urllib.error
import urllib.request
from pathlib import Path

import pytest

from clotho_mission.daemon.api import ApiServer
from clotho_mission.daemon.inbox import Inbox
from clotho_mission.daemon.lifecycle import State
from clotho_mission.daemon.service import Daemon
from daemon_support import TOKEN, TestClock, case1_plan, config


class NoVehicle:
    """A vehicle port that must never be used by these tests."""

    def __getattr__(self, name):
        raise AssertionError(f"the vehicle was used: {name}")


def request(address, method: str, path: str, body=None, token: str | None = TOKEN):
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(
        f"http://{address[0]}:{address[1]}{path}", data=data, method=method
    )
    if token is not None:
        req.add_header("Authorization", f"Bearer {token}")
    try:
        with urllib.request.urlopen(req, timeout=10) as resp:
            return resp.status, json.loads(resp.read())
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read())


@pytest.fixture
def served(tmp_path: Path):
    cfg = config(tmp_path)
    daemon = Daemon(cfg, NoVehicle(), TestClock())
    with ApiServer(daemon, cfg.api.bind, 0, cfg.api.token) as server:
        yield daemon, server


@pytest.mark.parametrize("token", [None, "", "wrong-token-wrong-token", TOKEN + "x", TOKEN[:-1]])
@pytest.mark.parametrize(
    ("method", "path"),
    [("GET", "/status"), ("POST", "/plan"), ("POST", "/start"), ("POST", "/abort")],
)
def test_every_request_without_the_right_token_is_refused_401(served, method, path, token):
    daemon, server = served
    body = {"t0_utc": "2027-01-01T00:00:00Z"} if method == "POST" else None
    status, answer = request(server.address, method, path, body, token=token)
    assert status == 401 and "token" in answer["error"]
    assert daemon.status.state is State.IDLE  # nothing happened


def test_the_api_listens_on_loopback_by_default(served):
    _, server = served
    assert server.address[0] == "127.0.0.1"


def test_binding_beyond_loopback_warns_loudly(tmp_path: Path, caplog):
    cfg = config(tmp_path)
    with caplog.at_level(logging.WARNING, logger="clotho_mission.daemon"):
        server = ApiServer(Daemon(cfg, NoVehicle(), TestClock()), "0.0.0.0", 0, cfg.api.token)
        server.httpd.server_close()
    assert any("WARNING" in r.getMessage() and "0.0.0.0" in r.getMessage() for r in caplog.records)


def test_status_with_the_token_and_refusals_with_reasons(served):
    daemon, server = served
    status, answer = request(server.address, "GET", "/status")
    assert status == 200 and answer["state"] == "idle" and answer["vehicle"] == "uav1"
    status, answer = request(server.address, "POST", "/start", {"t0_utc": "2027-01-01T00:00:00Z"})
    assert status == 409 and "no plan" in answer["error"]
    status, answer = request(server.address, "POST", "/abort", {})
    assert status == 409 and "nothing to abort" in answer["error"]
    status, answer = request(server.address, "POST", "/plan", {"format": "something else"})
    assert status == 400 and "format" in answer["error"]


def test_a_posted_plan_is_taken_up_and_persisted(served):
    daemon, server = served
    status, answer = request(server.address, "POST", "/plan", case1_plan())
    assert status == 202 and answer["state"] == "plan_received"
    assert answer["release_seq"] == 3 and answer["end_seq"] == 8
    saved = json.loads(daemon.store.path.read_text())
    assert saved["status"]["state"] == "plan_received"
    assert daemon.store.load_plan()["vehicles"][0]["id"] == "uav1"


def test_start_times_must_be_utc(served):
    daemon, server = served
    request(server.address, "POST", "/plan", case1_plan())
    daemon.status = dataclasses.replace(daemon.status, state=State.UPLOADED)
    for bad in ("tomorrow", "2027-01-01T00:00:00+02:00", 12):
        status, answer = request(server.address, "POST", "/start", {"t0_utc": bad})
        assert status == 400, answer


def test_the_inbox_takes_complete_files_and_moves_bad_ones_aside(tmp_path: Path):
    cfg = config(tmp_path)
    daemon = Daemon(cfg, NoVehicle(), TestClock())
    inbox = Inbox(cfg.inbox)
    (cfg.inbox / ".plan.json.part").write_text('{"format": ')  # a write in progress
    (cfg.inbox / "bad.json").write_text('{"format": "clotho-mission/fleet-plan", "version": 7}')
    (cfg.inbox / "plan.json").write_text(json.dumps(case1_plan()))
    assert inbox.poll(daemon.inbox_handler) == []  # first sight: not yet known complete
    outcomes = dict(inbox.poll(daemon.inbox_handler))
    assert outcomes["plan.json"] is None
    assert "version" in outcomes["bad.json"]
    assert ".plan.json.part" not in outcomes and (cfg.inbox / ".plan.json.part").exists()
    assert (cfg.inbox / "accepted" / "plan.json").exists()
    assert (cfg.inbox / "rejected" / "bad.json").exists()
    assert "version" in (cfg.inbox / "rejected" / "bad.json.reason.txt").read_text()
    assert daemon.status.state is State.PLAN_RECEIVED
