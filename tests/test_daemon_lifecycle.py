"""The daemon's lifecycle table, fed events: every allowed transition and every refusal."""

from __future__ import annotations

import itertools

import pytest

from clotho_mission.daemon.lifecycle import (
    TABLE,
    Event,
    Kind,
    State,
    Status,
    TransitionRefused,
    apply,
)

S, K = State, Kind
RELEASE_SEQ, END_SEQ, ON_ROUTE = 3, 13, 6

#: the specification, written out by hand (not read from TABLE): what each event does in each state
ALLOWED: dict[tuple[State, Kind], State] = {}
for s in (S.IDLE, S.UPLOAD_FAILED, S.UPLOADED, S.RELEASE_FAILED, S.ARRIVED, S.ABORTED):
    ALLOWED[(s, K.PLAN_POSTED)] = S.PLAN_RECEIVED
ALLOWED.update(
    {
        (S.PLAN_RECEIVED, K.UPLOAD_OK): S.UPLOADED,
        (S.PLAN_RECEIVED, K.UPLOAD_FAILED): S.UPLOAD_FAILED,
        (S.UPLOADED, K.START_REQUESTED): S.WAITING_T0,
        (S.RELEASE_FAILED, K.START_REQUESTED): S.WAITING_T0,
        (S.WAITING_T0, K.RELEASE_DUE): S.RELEASING,
        (S.WAITING_T0, K.ABORT): S.UPLOADED,
        (S.RELEASING, K.ABORT): S.UPLOADED,
        (S.RELEASING, K.RELEASED_OK): S.RELEASED,
        (S.RELEASING, K.RELEASE_FAILED): S.RELEASE_FAILED,
        (S.RELEASING, K.RELEASE_INTERRUPTED): S.WAITING_T0,
        (S.RELEASED, K.PROGRESS): S.KEEPING_TIME,
        (S.KEEPING_TIME, K.PROGRESS): S.KEEPING_TIME,
        (S.RELEASED, K.ARRIVAL): S.ARRIVED,
        (S.KEEPING_TIME, K.ARRIVAL): S.ARRIVED,
        (S.RELEASED, K.ABORT): S.ABORTED,
        (S.KEEPING_TIME, K.ABORT): S.ABORTED,
        (S.ABORTED, K.ABORT_SENT): S.ABORTED,
        (S.ARRIVED, K.PROGRESS): S.ARRIVED,
        (S.ABORTED, K.PROGRESS): S.ABORTED,
    }
)
for s in State:
    ALLOWED[(s, K.LINK_LOST)] = s
    ALLOWED[(s, K.LINK_REGAINED)] = s
    # a restart keeps the state; in flight it resumes keeping time (on the route)
    ALLOWED[(s, K.RESTART)] = S.KEEPING_TIME if s in (S.RELEASED, S.KEEPING_TIME) else s


def status_in(state: State) -> Status:
    return Status(state, "p1", RELEASE_SEQ, END_SEQ, 1.8e9, RELEASE_SEQ)


def event(kind: Kind) -> Event:
    return Event(kind, "p2", RELEASE_SEQ, END_SEQ, 1.9e9, ON_ROUTE, "because")


PAIRS = list(itertools.product(State, Kind))


@pytest.mark.parametrize(("state", "kind"), PAIRS, ids=[f"{s.value}-{k.value}" for s, k in PAIRS])
def test_every_event_in_every_state_is_allowed_or_refused_as_specified(state, kind):
    before = status_in(state)
    if (state, kind) in ALLOWED:
        assert apply(before, event(kind)).state is ALLOWED[(state, kind)]
    else:
        with pytest.raises(TransitionRefused) as refused:
            apply(before, event(kind))
        assert refused.value.state is state and refused.value.kind is kind
        assert refused.value.reason  # a reason a user can act on
        assert state.value in str(refused.value) and kind.value in str(refused.value)


def test_the_table_is_the_specification():
    assert set(TABLE) == set(ALLOWED)


def test_refusals_say_what_to_do():
    with pytest.raises(TransitionRefused, match="POST /abort first"):
        apply(status_in(S.KEEPING_TIME), event(K.PLAN_POSTED))
    with pytest.raises(TransitionRefused, match="no plan"):
        apply(Status(), event(K.START_REQUESTED))


def test_progress_to_the_end_item_is_the_arrival():
    flying = status_in(S.KEEPING_TIME)
    assert apply(flying, Event(K.PROGRESS, seq=END_SEQ - 1)).state is S.KEEPING_TIME
    arrived = apply(flying, Event(K.PROGRESS, seq=END_SEQ))
    assert arrived.state is S.ARRIVED and arrived.current_seq == END_SEQ


def test_released_stays_released_until_the_vehicle_reports_its_route():
    released = status_in(S.RELEASED)
    still = apply(released, Event(K.PROGRESS, seq=RELEASE_SEQ - 1))  # still the hold
    assert still.state is S.RELEASED
    assert apply(still, Event(K.PROGRESS, seq=RELEASE_SEQ)).state is S.KEEPING_TIME


def test_restart_in_flight_resyncs_the_current_item_or_arrives():
    flying = status_in(S.KEEPING_TIME)
    assert apply(flying, Event(K.RESTART, seq=9)).current_seq == 9
    assert apply(flying, Event(K.RESTART, seq=END_SEQ)).state is S.ARRIVED
    # no answer from the vehicle: the persisted item is kept
    assert apply(flying, Event(K.RESTART, seq=None)).current_seq == RELEASE_SEQ


def test_abort_in_flight_leaves_a_command_to_send_abort_before_release_sends_nothing():
    aborted = apply(status_in(S.KEEPING_TIME), event(K.ABORT))
    assert aborted.state is S.ABORTED and aborted.abort_pending
    assert not apply(aborted, Event(K.ABORT_SENT)).abort_pending
    cancelled = apply(status_in(S.WAITING_T0), event(K.ABORT))
    assert cancelled.state is S.UPLOADED and cancelled.t0_utc_s is None
    assert not cancelled.abort_pending


def test_link_loss_changes_only_the_link_flag():
    lost = apply(status_in(S.KEEPING_TIME), Event(K.LINK_LOST))
    assert lost == Status(
        S.KEEPING_TIME, "p1", RELEASE_SEQ, END_SEQ, 1.8e9, RELEASE_SEQ, link_up=False
    )
    assert apply(lost, Event(K.LINK_REGAINED)).link_up


def test_a_new_plan_forgets_the_old_flight():
    new = apply(status_in(S.ARRIVED), Event(K.PLAN_POSTED, "p9", 4, 20))
    assert new == Status(S.PLAN_RECEIVED, "p9", 4, 20)


def test_failures_carry_their_reason():
    failed = apply(status_in(S.PLAN_RECEIVED), Event(K.UPLOAD_FAILED, reason="NO_SPACE"))
    assert failed.state is S.UPLOAD_FAILED and failed.reason == "NO_SPACE"


@pytest.mark.parametrize("state", list(State))
def test_status_survives_its_json_form(state):
    status = Status(state, "p1", 3, 13, 1.8e9, 7, False, "why", True)
    assert Status.from_dict(status.to_dict()) == status
