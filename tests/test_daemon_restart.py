"""Restarts from the persisted state, fed through a recording vehicle: what is (not) sent."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from clotho_mission.daemon.lifecycle import State
from clotho_mission.daemon.service import Daemon
from clotho_mission.daemon.store import StateFileError, StateStore
from daemon_support import TestClock, case1_plan, config


class RecordingVehicle:
    """Answers MISSION_CURRENT with ``seq``; records every other call (each would send)."""

    def __init__(self, seq: int | None):
        self.seq = seq
        self.sent: list[str] = []

    def current_seq(self):
        return self.seq

    def close(self):
        pass

    def __getattr__(self, name):
        def record(*args, **kwargs):
            self.sent.append(name)
            raise AssertionError(f"{name} was called")

        return record


def persisted(tmp_path: Path, state: State) -> Daemon:
    """A daemon that took up case 1 and was killed in ``state``."""
    daemon = Daemon(config(tmp_path), RecordingVehicle(None), TestClock())
    daemon.post_plan(case1_plan(), "POST /plan")
    daemon.store.save(dataclasses.replace(daemon.status, state=state, t0_utc_s=1.8e9 + 60))
    return daemon


@pytest.mark.parametrize(
    ("seq", "expected"),
    [(3, State.RELEASED), (5, State.RELEASED), (2, State.WAITING_T0), (None, State.RELEASING)],
)
def test_killed_during_the_release_the_vehicle_item_decides_and_nothing_is_resent(
    tmp_path: Path, seq, expected
):
    first = persisted(tmp_path, State.RELEASING)
    vehicle = RecordingVehicle(seq)
    again = Daemon(first.config, vehicle, TestClock())
    assert again.resume().state is expected
    if seq is None:
        assert again.step().state is State.RELEASING  # asks again, sends nothing
    assert vehicle.sent == []


def test_a_plan_written_but_not_yet_in_the_state_is_taken_up_again(tmp_path: Path):
    first = persisted(tmp_path, State.UPLOADED)
    store = StateStore(first.config.state)
    store.save(dataclasses.replace(store.load(), plan_id="an-older-plan"))
    again = Daemon(first.config, RecordingVehicle(None), TestClock())
    status = again.resume()
    assert status.state is State.PLAN_RECEIVED and status.plan_id == first.plan.plan_id


def test_a_damaged_state_file_is_refused_not_guessed(tmp_path: Path):
    first = persisted(tmp_path, State.UPLOADED)
    first.config.state.write_text('{"format": "clotho-mission/daemon-state", "version": 1}')
    with pytest.raises(StateFileError, match="not a daemon state file"):
        Daemon(first.config, RecordingVehicle(None), TestClock()).resume()
