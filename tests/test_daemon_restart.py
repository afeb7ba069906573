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


class ItemsVehicle:
    """Reports items completed between the daemon's steps; records the airspeeds commanded."""

    def __init__(self, daemon_stop, batches):
        self.batches = list(batches)
        self.commanded: list[tuple[int, float]] = []
        self.looks = 0
        self.stop = daemon_stop

    def items_reached(self):
        self.looks += 1
        if not self.batches:
            self.stop()
            return []
        return self.batches.pop(0)

    def change_airspeed(self, airspeed_ms):
        self.commanded.append((self.looks, airspeed_ms))

    def close(self):
        pass


class RepeatingKeeper:
    """A keeper whose last command was 16.5 m/s: a completed speed item (seq 4) is answered by
    repeating it (control.keeper.ScheduleKeeper.on_item_reached), anything else is not."""

    def on_item_reached(self, state, reached_seq):
        return (state, 16.5) if reached_seq == 4 else (state, None)


def test_between_its_steps_the_daemon_answers_a_completed_speed_item_at_once(tmp_path: Path):
    """In flight, the daemon looks at the vehicle's completed items every ITEM_POLL_S between its
    steps (a mission's DO_CHANGE_SPEED overwrites the keeper's airspeed when the aircraft passes
    it; ArduPlane streams MISSION_CURRENT only once a second): the keeper's command goes out on the
    look that saw the item, not at the next step."""
    from clotho_mission.daemon import service

    daemon = Daemon(config(tmp_path), RecordingVehicle(None), TestClock())
    daemon.post_plan(case1_plan(), "POST /plan")
    daemon.status = dataclasses.replace(daemon.status, state=State.KEEPING_TIME)
    vehicle = ItemsVehicle(daemon.stop, [[], [3], [], [4], []])
    daemon.vehicle = vehicle
    daemon._keeping = service._Keeping(RepeatingKeeper(), object())
    steps = []
    daemon.step = lambda: steps.append(daemon.clock.time())  # the step's own I/O is not this test's
    daemon.run()
    assert vehicle.commanded == [(4, 16.5)]  # on the fourth look, the one that saw seq 4
    assert daemon.last_airspeed_ms == 16.5
    # every look came between two steps: at least period_s / ITEM_POLL_S of them per period
    assert len(steps) == 1 + (vehicle.looks - 1) // round(daemon.config.period_s / service.ITEM_POLL_S)
