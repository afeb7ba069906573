"""The download state machine fed events by hand: several requests in flight, re-requests,
a vehicle that goes quiet (MAVSDK's silent give-up), error ACKs. No sockets, no clock."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mavlink

from clotho_mission.mavlink.mission_download import DownloadPhase, DownloadProtocol
from clotho_mission.mavlink.mission_protocol import (
    AckReceived,
    CountReceived,
    DiscardReplies,
    Downloaded,
    Failed,
    ItemReceived,
    ProtocolStateError,
    SendAck,
    SendRequest,
    SendRequestList,
    Timeout,
    TransferTiming,
)
from clotho_mission.mission.items import MissionItem

TIMEOUT = Timeout()
ACK_ACCEPTED = SendAck(mavlink.MAV_MISSION_ACCEPTED)
LIST = (DiscardReplies(), SendRequestList())


def item(seq: int) -> ItemReceived:
    return ItemReceived(seq, MissionItem(seq, 3, 16, x=seq, y=-seq, z=100.0))


def machine(window: int = 4, **timing) -> DownloadProtocol:
    args = {"timeout_s": 1.5, "retries": 5, "item_timeout_s": 0.25} | timing
    down = DownloadProtocol(TransferTiming(**args), window=window)
    assert down.start(0.0).send == LIST
    return down


def requested(step) -> list[int]:
    return [c.seq for c in step.send if isinstance(c, SendRequest)]


def test_several_requests_are_kept_in_flight_and_any_order_is_taken():
    """ArduPilot answers any order; MAVProxy's wp list reads 5x faster by not waiting for each."""
    down = machine(window=4)
    assert requested(down.handle(CountReceived(10), 0.1)) == [0, 1, 2, 3]
    for seq in (1, 0, 2):
        assert requested(down.handle(item(seq), 0.12)) == []  # the burst is not in yet
    step = down.handle(item(3), 0.13)
    assert down.done == 4 and requested(step) == [4, 5, 6, 7]
    for seq in (4, 5, 6):
        down.handle(item(seq), 0.14)
    step = down.handle(item(7), 0.15)
    assert requested(step) == [8, 9]
    down.handle(item(8), 0.16)
    step = down.handle(item(9), 0.17)
    assert step.send[-2:] == (ACK_ACCEPTED, ACK_ACCEPTED)  # the vehicle waits for this ACK
    assert isinstance(step.outcome, Downloaded)
    assert [it.seq for it in step.outcome.items] == list(range(10))
    assert down.phase is DownloadPhase.DONE


def test_what_did_not_arrive_is_asked_for_again_after_item_timeout():
    down = machine(window=4)
    down.handle(CountReceived(6), 0.0)
    for seq in (0, 2, 3):
        down.handle(item(seq), 0.05)
    assert down.handle(TIMEOUT, 0.2).send == ()  # an early wake-up
    # the next burst asks for the missing 1 first, then for what follows it
    assert requested(down.handle(TIMEOUT, 0.25)) == [1, 4, 5]


def test_a_rewound_sequential_server_is_walked_forward_over_items_we_hold():
    """MAVSDK answers only its next seq; a late duplicate (here item 1) rewinds it behind us."""
    down = machine(window=4)
    down.handle(CountReceived(8), 0.0)
    for seq in range(4):
        down.handle(item(seq), 0.01)
    down.handle(item(1), 0.02)  # a duplicate: last seen is now 1
    assert requested(down.handle(TIMEOUT, 0.26)) == [2, 3, 4, 5, 6, 7]


def test_duplicate_items_are_kept_once():
    down = machine(window=2)
    down.handle(CountReceived(2), 0.0)
    down.handle(item(0), 0.01)
    assert down.handle(item(0), 0.02).send == ()
    outcome = down.handle(item(1), 0.03).outcome
    assert isinstance(outcome, Downloaded) and len(outcome.items) == 2


def test_items_outside_the_mission_are_ignored():
    down = machine()
    down.handle(CountReceived(3), 0.0)
    assert down.handle(item(3), 0.01).send == () and down.done == 0


def test_count_request_is_sent_again_then_the_download_times_out():
    down = machine(retries=2)
    assert down.handle(TIMEOUT, 1.0).send == ()  # early
    assert down.handle(TIMEOUT, 1.5).send == LIST
    assert down.handle(TIMEOUT, 3.0).send == LIST
    outcome = down.handle(TIMEOUT, 4.5).outcome
    assert isinstance(outcome, Failed) and outcome.result == "TIMEOUT"
    assert outcome.reason == "no MISSION_COUNT after 3 requests" and not outcome.incomplete


def test_an_empty_mission_is_read_and_acknowledged():
    down = machine()
    step = down.handle(CountReceived(0, opaque_id=5), 0.1)
    assert step.send == (ACK_ACCEPTED, ACK_ACCEPTED)
    assert step.outcome == Downloaded((), opaque_id=5)


def test_a_vehicle_that_gives_up_silently_gets_a_new_request_list():
    """MAVSDK drops a transfer after about 2.5 s without a word: list again, walk from 0."""
    down = machine(window=2)
    down.handle(CountReceived(4), 0.0)
    down.handle(item(0), 0.01)
    down.handle(item(1), 0.02)  # next burst: 2, 3
    t = 0.02
    while down.phase is DownloadPhase.RECEIVING:
        t = down.wake_at
        step = down.handle(TIMEOUT, t)
    assert step.send == LIST and down.phase is DownloadPhase.RELISTING
    assert t - 0.02 > 1.5  # only after timeout_s without any item
    assert requested(down.handle(CountReceived(4), t + 0.1)) == [0, 1, 2, 3]
    down.handle(item(2), t + 0.2)
    outcome = down.handle(item(3), t + 0.2).outcome
    assert isinstance(outcome, Downloaded) and len(outcome.items) == 4


def test_a_mission_that_changed_during_the_download_fails():
    down = machine(window=2)
    down.handle(CountReceived(4), 0.0)
    t = 0.0
    while down.phase is DownloadPhase.RECEIVING:
        t = down.wake_at
        down.handle(TIMEOUT, t)
    outcome = down.handle(CountReceived(5), t + 0.1).outcome
    assert isinstance(outcome, Failed) and outcome.result == "CHANGED"


def test_no_new_item_for_retries_timeouts_fails():
    """Something is heard (stale duplicates), but nothing new: fails after retries x timeout_s."""
    down = machine(window=2, retries=2, timeout_s=1.0, item_timeout_s=0.25)
    down.handle(CountReceived(4), 0.0)
    down.handle(item(0), 0.0)
    down.handle(item(1), 0.0)
    outcome = None
    t = 0.0
    while outcome is None:
        t = down.wake_at
        down.handle(item(1), t - 0.01)  # the vehicle keeps repeating item 1
        outcome = down.handle(TIMEOUT, t).outcome
    assert isinstance(outcome, Failed) and outcome.result == "TIMEOUT"
    assert outcome.reason == "read 2 of 4 items, then nothing"
    assert t > 2.0


@pytest.mark.parametrize("phase_items", [False, True])
def test_error_ack_fails_and_accepted_or_invalid_sequence_do_not(phase_items):
    down = machine()
    if phase_items:
        down.handle(CountReceived(3), 0.0)
    for harmless in (mavlink.MAV_MISSION_ACCEPTED, mavlink.MAV_MISSION_INVALID_SEQUENCE):
        assert down.handle(AckReceived(harmless), 0.1).outcome is None
    outcome = down.handle(AckReceived(mavlink.MAV_MISSION_UNSUPPORTED), 0.2).outcome
    assert isinstance(outcome, Failed) and outcome.result == "UNSUPPORTED"


def test_events_outside_a_download_are_refused():
    down = DownloadProtocol()
    with pytest.raises(ProtocolStateError):
        down.handle(CountReceived(1), 0.0)
    down.start(0.0)
    down.handle(CountReceived(0), 0.1)
    with pytest.raises(ProtocolStateError):
        down.handle(TIMEOUT, 0.2)
