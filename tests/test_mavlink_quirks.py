"""ArduPilot's quirks and error ACKs, against a scripted vehicle-side peer that speaks real
MAVLink 2 bytes over a real UDP socket (tests/sim/scripted_vehicle.py)."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mavlink
from tests.sim.missions import make_mission, wire_keys
from tests.sim.scripted_vehicle import Script, ScriptedVehicle

from clotho_mission.errors import UploadError
from clotho_mission.mavlink.link import open_link
from clotho_mission.mavlink.mission_client import (
    MissionClient,
    result_name,
    result_sentence,
    verify_mission,
)
from clotho_mission.mission.items import MissionItem


def run_upload(script: Script, items, **client_args):
    vehicle = ScriptedVehicle(script)
    try:
        with open_link(vehicle.connection) as link:
            client = MissionClient(link, 1, 1, vehicle_name="uav2", **client_args)
            try:
                report = client.upload(items)
                back = client.download()
            except UploadError as exc:
                return vehicle, exc, None
            return vehicle, report, back
    finally:
        vehicle.close()


def stored_items(vehicle):
    return [
        MissionItem(
            m.seq,
            m.frame,
            m.command,
            m.param1,
            m.param2,
            m.param3,
            m.param4,
            m.x,
            m.y,
            m.z,
            bool(m.autocontinue),
        )
        for m in vehicle.stored
    ]


def test_legacy_mission_request_is_answered_with_mission_item_int():
    items = make_mission(60)
    vehicle, report, back = run_upload(Script(request_message="MISSION_REQUEST"), items)
    assert report.items == 60
    assert vehicle.events.items_received == list(range(60))  # each once, as MISSION_ITEM_INT
    assert wire_keys(stored_items(vehicle)) == wire_keys(items)
    # ArduPilot's read-back rewrites (home, frames) are not differences ...
    assert verify_mission(items, back, "ardupilot") == []
    # ... but they are for an exact store
    assert {d.field for d in verify_mission(items, back, "generic")} >= {"frame", "x"}


def test_duplicate_requests_are_skipped_and_invalid_sequence_is_not_final():
    items = make_mission(80)
    vehicle, report, _ = run_upload(Script(duplicate_requests=True), items)
    assert report.items == 80
    # a duplicate of the current request is answered again (the vehicle then says INVALID_SEQUENCE,
    # which is not final); nothing stale is answered: items arrive in non-decreasing order
    received = vehicle.events.items_received
    assert received == sorted(received) and set(received) == set(range(80))
    assert mavlink.MAV_MISSION_INVALID_SEQUENCE in vehicle.events.acks_sent
    assert vehicle.events.acks_sent[-1] == mavlink.MAV_MISSION_ACCEPTED
    assert wire_keys(stored_items(vehicle)) == wire_keys(items)


def test_no_space_right_after_boot_is_retried():
    items = make_mission(20)
    vehicle, report, _ = run_upload(Script(no_space_first=2), items, boot_retry_delay_s=0.05)
    assert report.items == 20 and report.retries >= 2
    assert vehicle.events.counts == 3


def test_no_space_that_persists_is_reported_with_the_vehicles_words():
    vehicle, err, _ = run_upload(
        Script(no_space_first=10), make_mission(20), boot_retries=2, boot_retry_delay_s=0.02
    )
    assert isinstance(err, UploadError)
    assert err.result == "NO_SPACE" and err.vehicle == "uav2"
    assert "more items than the vehicle can store" in str(err)
    assert "Only 0 items are supported" in str(err)
    assert vehicle.events.counts == 3


@pytest.mark.parametrize(
    "result",
    [
        mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
        mavlink.MAV_MISSION_INVALID_PARAM7,
        mavlink.MAV_MISSION_DENIED,
        mavlink.MAV_MISSION_ERROR,
    ],
)
def test_error_ack_mid_upload_fails_clearly_and_warns_of_the_partial_mission(result):
    _, err, _ = run_upload(Script(error_after_item=(5, result)), make_mission(20))
    assert isinstance(err, UploadError)
    assert err.result == result_name(result) and err.operation == "upload"
    assert result_sentence(result) in str(err)
    assert "uav2 now holds an incomplete mission: do not fly it; re-run upload" in str(err)


def test_denied_count_is_final():
    vehicle, err, _ = run_upload(Script(deny_count=mavlink.MAV_MISSION_DENIED), make_mission(10))
    assert isinstance(err, UploadError) and err.result == "DENIED"
    assert vehicle.events.counts == 1


def test_every_mission_result_has_a_sentence():
    for value in mavlink.enums["MAV_MISSION_RESULT"]:
        if value < 16:
            assert not result_sentence(value).startswith("the vehicle answered with unknown")


def test_silent_vehicle_after_item_times_out_naming_the_vehicle():
    _, err, _ = run_upload(Script(silent_after_item=7), make_mission(20), timeout_s=0.1, retries=2)
    assert isinstance(err, UploadError) and err.result == "TIMEOUT"
    assert "uav2 now holds an incomplete mission" in str(err)


def test_set_current_uses_the_command_and_falls_back_when_unsupported():
    for result, expect_fallback in (
        (mavlink.MAV_RESULT_ACCEPTED, False),
        (mavlink.MAV_RESULT_UNSUPPORTED, True),
    ):
        script = Script(set_current_result=result, answer_mission_set_current=True)
        with ScriptedVehicle(script) as vehicle, open_link(vehicle.connection) as link:
            client = MissionClient(link, 1, 1, timeout_s=0.5)
            client.upload(make_mission(10))
            client.set_current(4)
            assert vehicle.current_seq == 4
            assert (vehicle.events.mission_set_current > 0) == expect_fallback


def test_set_current_refused_raises():
    script = Script(set_current_result=mavlink.MAV_RESULT_DENIED)
    with ScriptedVehicle(script) as vehicle, open_link(vehicle.connection) as link:
        client = MissionClient(link, 1, 1, timeout_s=0.5, vehicle_name="uav3")
        with pytest.raises(UploadError) as info:
            client.set_current(4)
    assert info.value.result == "DENIED" and info.value.operation == "set_current"


def test_messages_for_another_system_are_ignored_by_the_client():
    """The scripted vehicle is system 7; a client for system 1 on that link never sees it."""
    with ScriptedVehicle(Script(), sysid=7) as vehicle, open_link(vehicle.connection) as link:
        client = MissionClient(link, 1, 1, timeout_s=0.1, retries=1, vehicle_name="uav1")
        with pytest.raises(UploadError) as info:
            client.upload(make_mission(5))
        assert info.value.result == "TIMEOUT"
        assert vehicle.events.foreign >= 1 and vehicle.events.counts == 0


def test_verify_reports_real_differences():
    sent = make_mission(30)
    changed = list(sent)
    changed[5] = MissionItem(5, 6, 16, param2=25.0, x=sent[5].x + 1, y=sent[5].y, z=sent[5].z + 1.0)
    diffs = verify_mission(sent, changed[:-1], "ardupilot")
    fields = {(d.seq, d.field) for d in diffs}
    assert (None, "item count") in fields and (5, "x") in fields and (5, "z") in fields
    assert "item 5: x sent" in " ".join(str(d) for d in diffs)


def test_lost_final_ack_is_settled_by_reading_the_mission_back():
    items = make_mission(30)
    vehicle, report, _ = run_upload(
        Script(drop_final_ack=True), items, timeout_s=0.2, autopilot="ardupilot"
    )
    assert report.items == 30 and not report.acknowledged
    assert "confirmed by read-back" in " ".join(report.warnings)
    assert wire_keys(stored_items(vehicle)) == wire_keys(items)


def test_vehicle_that_abandons_the_transfer_gets_a_restart():
    items = make_mission(30)
    vehicle, report, _ = run_upload(Script(give_up_after_item=12), items, timeout_s=0.2)
    assert report.items == 30 and report.restarts == 1
    assert vehicle.events.counts == 2
    assert wire_keys(stored_items(vehicle)) == wire_keys(items)


def test_stale_request_is_not_answered():
    items = make_mission(30)
    vehicle, report, _ = run_upload(Script(stale_request_before=10), items)
    assert report.items == 30
    assert vehicle.events.items_received == list(range(30))  # the stale request for 7 got nothing
    assert mavlink.MAV_MISSION_INVALID_SEQUENCE not in vehicle.events.acks_sent
