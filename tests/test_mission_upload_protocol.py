"""The upload state machine fed events by hand: every ground-side quirk of the mission protocol
(shared/reference/autopilot-sitl.md, "Mission protocol as seen from the ground"), no sockets, no
clock, no sleeping. Times are the ``now`` each event is handed in with."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mavlink

from clotho_mission.mavlink.mission_protocol import (
    AckReceived,
    Discard,
    Failed,
    ItemRequested,
    ProtocolStateError,
    ReadBack,
    ReadBackResult,
    SendCount,
    SendItem,
    Timeout,
    TransferTiming,
    Uploaded,
)
from clotho_mission.mavlink.mission_upload import UploadPhase, UploadProtocol

ACCEPTED = AckReceived(mavlink.MAV_MISSION_ACCEPTED)
NO_SPACE = AckReceived(mavlink.MAV_MISSION_NO_SPACE)
INVALID_SEQUENCE = AckReceived(mavlink.MAV_MISSION_INVALID_SEQUENCE)
TIMEOUT = Timeout()


def machine(n: int = 5, max_restarts: int = 2, **timing) -> UploadProtocol:
    args = {"timeout_s": 1.5, "retries": 5, "item_timeout_s": 0.25} | timing
    up = UploadProtocol(n, TransferTiming(**args), max_restarts=max_restarts)
    assert up.start(0.0).send == (SendCount(n),)
    return up


def sent(step) -> list:
    """What a step sends on the wire."""
    return list(step.send)


def answer_all(up: UploadProtocol, seqs, t0: float = 0.01, dt: float = 0.02) -> float:
    """Hand in requests for ``seqs`` (answered with their item); returns the time after."""
    t = t0
    for seq in seqs:
        assert sent(up.handle(ItemRequested(seq), t)) == [SendItem(seq)]
        t += dt
    return t


def test_each_request_gets_its_item_and_accepted_ends_the_upload():
    up = machine(3)
    progress = []
    for seq in range(3):
        assert up.handle(ItemRequested(seq), 0.1 * (seq + 1)).send == (SendItem(seq),)
        progress.append(up.items_sent)
    assert progress == [1, 2, 3]
    done = up.handle(AckReceived(mavlink.MAV_MISSION_ACCEPTED, opaque_id=77), 0.4)
    assert done.outcome == Uploaded(resent=0, restarts=0, opaque_id=77)
    assert up.phase is UploadPhase.DONE


def test_legacy_mission_request_and_request_int_are_one_event():
    """ArduPilot asks with MISSION_REQUEST (40), MAVSDK with MISSION_REQUEST_INT (51): the driver
    hands both in as ItemRequested, and either is answered with the item (MISSION_ITEM_INT)."""
    up = machine(2)
    assert sent(up.handle(ItemRequested(0), 0.1)) == [SendItem(0)]


def test_duplicate_request_for_the_current_item_is_answered_again_and_counted():
    up = machine(4)
    answer_all(up, [0, 1])
    assert sent(up.handle(ItemRequested(1), 0.1)) == [SendItem(1)]
    assert up.resent == 1


def test_stale_request_below_the_highest_is_not_answered():
    up = machine(6)
    answer_all(up, [0, 1, 2, 3])
    step = up.handle(ItemRequested(1), 0.2)
    assert step.send == () and step.outcome is None
    answer_all(up, [4, 5], t0=0.25)
    assert up.handle(ACCEPTED, 0.4).outcome == Uploaded(resent=0, restarts=0)


def test_invalid_sequence_is_not_final_while_requests_keep_coming():
    up = machine(4)
    answer_all(up, [0, 1, 1])  # ArduPilot re-requested 1; our second copy confuses it
    step = up.handle(INVALID_SEQUENCE, 0.1)
    assert step.send == () and step.outcome is None
    answer_all(up, [2, 3], t0=0.12)
    outcome = up.handle(ACCEPTED, 0.2).outcome
    assert isinstance(outcome, Uploaded) and outcome.acknowledged
    assert outcome.warnings == ("vehicle reported INVALID_SEQUENCE after item 1",)


def test_request_beyond_the_mission_is_ignored():
    up = machine(3)
    assert up.handle(ItemRequested(3), 0.1).send == ()
    assert up.phase is UploadPhase.COUNTING  # nothing sent yet: a timeout re-sends the COUNT


def test_no_space_right_after_boot_waits_then_sends_the_count_again():
    up = machine(5, boot_retries=3, boot_retry_delay_s=1.0)
    step = up.handle(NO_SPACE, 0.05)
    assert step.send == () and step.outcome is None
    assert up.phase is UploadPhase.BOOT_BACKOFF and up.wake_at == pytest.approx(1.05)
    # what the refused transfer still says is forgotten, not answered
    assert up.handle(ItemRequested(0), 0.5).send == ()
    assert up.handle(TIMEOUT, 0.9).send == ()  # an early wake-up
    assert up.handle(TIMEOUT, 1.05).send == (Discard(), SendCount(5))
    assert up.wake_at == pytest.approx(1.05 + 1.5)
    answer_all(up, range(5), t0=1.1)
    assert up.handle(ACCEPTED, 1.3).outcome == Uploaded(resent=1, restarts=0)


def test_no_space_that_persists_fails_without_claiming_a_partial_mission():
    up = machine(5, boot_retries=2, boot_retry_delay_s=0.5)
    t = 0.0
    for _ in range(2):
        up.handle(NO_SPACE, t)
        assert up.handle(TIMEOUT, t + 0.5).send == (Discard(), SendCount(5))
        t += 0.6
    outcome = up.handle(NO_SPACE, t).outcome
    assert isinstance(outcome, Failed) and outcome.result == "NO_SPACE"
    assert "more items than the vehicle can store" in outcome.reason
    assert not outcome.incomplete  # a refused MISSION_COUNT leaves the stored mission alone
    assert up.phase is UploadPhase.FAILED


def test_no_space_mid_transfer_is_final_and_leaves_an_incomplete_mission():
    up = machine(5)
    answer_all(up, [0, 1])
    outcome = up.handle(NO_SPACE, 0.1).outcome
    assert isinstance(outcome, Failed) and outcome.result == "NO_SPACE" and outcome.incomplete
    assert "(after item 1 of 5)" in outcome.reason


@pytest.mark.parametrize(
    ("result", "incomplete"),
    [(mavlink.MAV_MISSION_DENIED, False), (mavlink.MAV_MISSION_UNSUPPORTED_FRAME, True)],
)
def test_an_error_ack_on_the_count_is_final(result, incomplete):
    outcome = machine(5).handle(AckReceived(result), 0.1).outcome
    assert isinstance(outcome, Failed) and outcome.incomplete is incomplete


def test_lost_count_is_sent_again_then_the_upload_times_out():
    up = machine(5)
    t = 0.0
    for _ in range(5):
        t = up.wake_at
        assert up.handle(TIMEOUT, t).send == (SendCount(5),)
    outcome = up.handle(TIMEOUT, up.wake_at).outcome
    assert isinstance(outcome, Failed) and outcome.result == "TIMEOUT"
    assert "no item request after 6 x 1.5 s" in outcome.reason
    assert up.resent == 5


def test_early_timeout_does_nothing():
    up = machine(5)
    assert up.handle(TIMEOUT, 1.0).send == ()


def test_slow_next_request_gets_one_quick_resend_then_one_more_at_the_timeout():
    up = machine(5)
    answer_all(up, [0, 1, 2], t0=0.0, dt=0.0)
    assert up.wake_at == pytest.approx(0.25)  # item_timeout_s
    assert up.handle(TIMEOUT, 0.25).send == (SendItem(2),)
    assert up.wake_at == pytest.approx(1.5)
    assert up.handle(TIMEOUT, 1.5).send == (SendItem(2),)
    assert up.resent == 2 and up.phase is UploadPhase.SENDING


def test_vehicle_that_gives_up_silently_gets_a_new_count_and_a_fresh_transfer():
    """MAVSDK gives up after about 2.5 s without sending anything: the upload restarts."""
    up = machine(5)
    answer_all(up, [0, 1, 2], t0=0.0, dt=0.0)
    up.handle(TIMEOUT, 0.25)
    up.handle(TIMEOUT, 1.5)
    assert up.handle(TIMEOUT, 3.0).send == (SendCount(5),)
    assert up.phase is UploadPhase.RESTARTING and up.restarts == 1
    assert up.handle(ItemRequested(1), 3.05).send == ()  # a late request of the old transfer
    answer_all(up, range(5), t0=3.1)
    assert up.handle(ACCEPTED, 3.3).outcome == Uploaded(resent=3, restarts=1)


def test_accepted_during_a_restart_is_stale():
    up = machine(3)
    answer_all(up, [0, 1], t0=0.0, dt=0.0)
    for t in (0.25, 1.5, 3.0):
        up.handle(TIMEOUT, t)
    assert up.phase is UploadPhase.RESTARTING
    assert up.handle(ACCEPTED, 3.1).outcome is None


def test_old_transfer_that_is_alive_after_all_is_carried_on():
    """MAVSDK ignores a second MISSION_COUNT while it receives: its next request continues."""
    up = machine(5)
    answer_all(up, [0, 1, 2], t0=0.0, dt=0.0)
    for t in (0.25, 1.5, 3.0):
        up.handle(TIMEOUT, t)
    assert sent(up.handle(ItemRequested(3), 3.1)) == [SendItem(3)]
    assert up.phase is UploadPhase.SENDING


def test_restarts_are_bounded():
    up = machine(5, max_restarts=1)
    answer_all(up, [0, 1], t0=0.0, dt=0.0)
    for t in (0.25, 1.5, 3.0):
        up.handle(TIMEOUT, t)
    answer_all(up, [1], t0=3.1)  # the old transfer went on, then stalled again
    up.handle(TIMEOUT, 3.35)
    up.handle(TIMEOUT, 4.6)
    outcome = up.handle(TIMEOUT, 6.1).outcome
    assert isinstance(outcome, Failed) and outcome.result == "TIMEOUT" and outcome.incomplete
    assert "stopped requesting at item 1 of 5, 1 restarts" in outcome.reason


def test_a_vehicle_silent_for_retries_timeouts_fails_naming_the_item():
    timing = TransferTiming(timeout_s=0.1, retries=2, item_timeout_s=0.1)
    up = UploadProtocol(5, timing, max_restarts=5)
    up.start(0.0)
    up.handle(ItemRequested(0), 0.0)
    outcome = None
    t = 0.0
    while outcome is None:
        t = up.wake_at
        outcome = up.handle(TIMEOUT, t).outcome
    assert isinstance(outcome, Failed) and outcome.result == "TIMEOUT"
    assert "stopped answering after requesting item 0 of 5" in outcome.reason


def test_lost_final_ack_is_settled_by_reading_the_mission_back():
    up = machine(3)
    answer_all(up, range(3), t0=0.0, dt=0.0)
    up.handle(TIMEOUT, 0.25)  # the quick re-send of the last item
    assert up.handle(TIMEOUT, 1.5).send == (ReadBack(),)
    assert up.phase is UploadPhase.CONFIRMING
    with pytest.raises(ProtocolStateError):
        up.handle(ItemRequested(0), 1.6)  # the driver reads back before anything else
    outcome = up.handle(ReadBackResult(matches=True), 1.8).outcome
    assert isinstance(outcome, Uploaded) and not outcome.acknowledged
    assert outcome.warnings == ("final MISSION_ACK lost; confirmed by read-back",)


def test_read_back_that_differs_restarts_the_transfer():
    up = machine(3)
    answer_all(up, range(3), t0=0.0, dt=0.0)
    up.handle(TIMEOUT, 0.25)
    up.handle(TIMEOUT, 1.5)
    assert up.handle(ReadBackResult(matches=False), 1.8).send == (SendCount(3),)
    assert up.phase is UploadPhase.RESTARTING and up.restarts == 1
    answer_all(up, range(3), t0=1.9)
    assert up.handle(ACCEPTED, 2.0).outcome == Uploaded(resent=2, restarts=1)


def test_events_after_the_outcome_or_out_of_place_are_refused():
    up = UploadProtocol(2)
    with pytest.raises(ProtocolStateError):
        up.handle(TIMEOUT, 0.0)  # not started
    up.start(0.0)
    with pytest.raises(ProtocolStateError):
        up.start(0.0)
    with pytest.raises(ProtocolStateError):
        up.handle(ReadBackResult(True), 0.1)  # nothing asked for a read-back
    answer_all(up, range(2))
    up.handle(ACCEPTED, 0.1)
    with pytest.raises(ProtocolStateError):
        up.handle(ItemRequested(0), 0.2)


def test_an_empty_upload_is_not_a_transfer():
    with pytest.raises(ValueError):
        UploadProtocol(0)
