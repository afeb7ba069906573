"""The fleet clock shared between daemons (issue 9, item 3), pure: the V2_EXTENSION payload, the
peer table, and the one-leader machine that makes every daemon follow one clock."""

from __future__ import annotations

import math
import os
from dataclasses import replace

import pytest

from clotho_mission.control import clock_share as share
from clotho_mission.control.fleet_clock import ClockParams

os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import ardupilotmega as apm  # noqa: E402

T = 1_800_000_000.0  # UTC seconds


def inputs(sysid: int, stamp: float, **kw) -> share.ClockInputs:
    base = dict(
        active=True, in_flight=True, error_m=0.0, v_planned_ms=18.0, ground_min_ms=12.0,
        ground_max_ms=25.0, arrival_utc_s=T + 200.0, tau_utc_s=stamp, rate=1.0,
        leader=sysid,
    )  # fmt: skip
    base.update(kw)
    return share.ClockInputs(sysid, stamp, **base)


def test_the_payload_crosses_mavlink_as_a_v2_extension_broadcast_and_comes_back_the_same():
    x = inputs(3, T + 0.125, error_m=-4.5, ground_min_ms=5.75, tau_utc_s=T - 2.0625, rate=0.8125,
               leader=1, in_flight=False)  # fmt: skip
    payload = share.encode(x)
    msg = apm.MAVLink_v2_extension_message(
        0, 0, 0, share.MESSAGE_TYPE, list(payload.ljust(249, b"\0"))
    )
    wire = msg.pack(apm.MAVLink(None, srcSystem=255, srcComponent=190))
    assert len(wire) <= 71  # the bandwidth the README states: MAVLink 2 trims the zeros
    (got,) = apm.MAVLink(None).parse_buffer(wire)
    assert got.target_system == 0  # broadcast: autopilots forward it on every other link
    assert share.decode(got.message_type, got.payload) == x
    # exact where the clock lives (float64), float32 where metres and m/s are enough
    y = share.decode(share.MESSAGE_TYPE, share.encode(replace(x, tau_utc_s=T + 0.1, error_m=0.1)))
    assert y.tau_utc_s == T + 0.1 and y.error_m == pytest.approx(0.1, abs=1e-6)


def test_what_is_not_the_exchange_is_not_taken_for_it():
    good = share.encode(inputs(2, T))
    assert share.decode(share.MESSAGE_TYPE + 1, good) is None  # somebody else's extension
    assert share.decode(share.MESSAGE_TYPE, bytes([share.VERSION + 1]) + good[1:]) is None
    assert share.decode(share.MESSAGE_TYPE, b"") is None
    bad_rate = share.encode(inputs(2, T, rate=math.nan))
    assert share.decode(share.MESSAGE_TYPE, bad_rate) is None


def test_the_peer_table_keeps_each_peers_latest_and_drops_the_silent_ones():
    table = share.PeerTable()
    table = table.heard(inputs(2, T + 1.0, error_m=1.0), peers=[2, 3])
    table = table.heard(inputs(2, T + 0.5, error_m=9.0), peers=[2, 3])  # late, out of order
    table = table.heard(inputs(7, T + 1.0), peers=[2, 3])  # not one of ours
    table = table.heard(inputs(3, T + 1.0), peers=[2, 3])
    assert table.latest[2].error_m == 1.0 and 7 not in table.latest
    assert [x.sysid for x in table.fresh(T + 5.0, timeout_s=5.0)] == [2, 3]
    table = table.heard(inputs(3, T + 3.0), peers=[2, 3])
    assert [x.sysid for x in table.fresh(T + 7.0, timeout_s=5.0)] == [3]  # 2 silent 6 s: dropped
    assert table.ever == {2, 3}


class Net:
    """Daemons stepping every second at their own phases; a message reaches the others
    ``latency_s`` after it is sent; ``silent`` daemons neither step nor send."""

    def __init__(self, sysids, phases, latency_s=0.2, deficits=None, timeout_s=5.0):
        self.p = share.ShareParams(ClockParams(), timeout_s)
        self.sysids, self.phases, self.latency = sysids, dict(zip(sysids, phases)), latency_s
        self.deficit = deficits or {}
        self.states = {s: share.ShareState(s) for s in sysids}
        self.tables = {s: share.PeerTable() for s in sysids}
        self.sent: list[tuple[float, share.ClockInputs]] = []
        self.silent: set[int] = set()
        self.last: dict[int, share.ShareStep] = {}

    def run(self, t_from: float, t_to: float):
        """Step every daemon through (t_from, t_to], in time order; yields (t, sysid, step)."""
        events = sorted((T + n + self.phases[s], s) for s in self.sysids
                        for n in range(int(t_from) - 1, int(t_to) + 1)
                        if t_from < n + self.phases[s] <= t_to)  # fmt: skip
        for now, s in events:
            if s in self.silent:
                continue
            table = self.tables[s]
            for sent_at, x in self.sent:
                if x.sysid != s and sent_at + self.latency <= now:
                    table = table.heard(x)
            self.tables[s] = table
            deficit = self.deficit.get(s, 0.0)
            own = inputs(
                s,
                now,
                ground_min_ms=12.0 - deficit,
                ground_max_ms=(19.0 if s in self.deficit else 25.0) - deficit,
            )
            out = share.step(self.p, self.states[s], table, own, now)
            self.states[s], self.last[s] = out.state, out
            self.sent.append((now, share.with_clock(own, out)))
            yield now, s, out


def tau_of(step: share.ShareStep, at: float) -> float:
    return step.state.clock.tau_s + step.rate * (at - step.state.clock.t_s)


def test_three_daemons_stepping_out_of_phase_follow_one_clock_that_slows_for_the_slowest():
    """Vehicle 2 cannot make its planned ground speed in a 6 m/s deficit with 19 m/s of airspeed:
    the clock slows for everybody, and the three daemons, each stepping at its own instant, have
    the same tau and rate at every instant (the clock's rate changes at most 0.02/s^2 over a
    message's age; a follower running its own copy of the update would drift apart)."""
    net = Net([1, 2, 3], [0.0, 0.37, 0.81], deficits={2: 6.0})
    worst = 0.0
    for now, _s, out in net.run(0.0, 60.0):
        if now > T + 3.0:
            leader = net.last[1]
            assert out.state.leader == 1
            worst = max(worst, abs(tau_of(out, now) - tau_of(leader, now)))
            assert out.rate == pytest.approx(leader.rate, abs=0.025)
    assert worst < 0.02
    assert net.last[1].mode == "leading" and net.last[3].mode == "following"
    assert net.last[1].rate == pytest.approx((19.0 - 6.0) / 18.0, abs=0.01)  # all it has


def test_when_the_leader_falls_silent_the_next_takes_over_without_a_jump():
    net = Net([1, 2, 3], [0.0, 0.37, 0.81], deficits={3: 6.0})
    list(net.run(0.0, 30.0))
    before = {s: tau_of(net.last[s], T + 30.0) for s in (2, 3)}
    net.silent.add(1)
    list(net.run(30.0, 45.0))
    assert net.last[2].mode == "leading" and net.last[3].state.leader == 2
    at = T + 45.0
    assert abs(tau_of(net.last[2], at) - tau_of(net.last[3], at)) < 0.02
    # no jump: 15 s on, tau moved by the rate it had (within the rate's own change)
    rate = net.last[2].rate
    assert tau_of(net.last[2], at) - before[2] == pytest.approx(15.0 * rate, abs=0.5)


def test_a_daemon_that_hears_nobody_keeps_its_own_clock_and_then_joins_the_leader():
    net = Net([1, 2], [0.0, 0.5])
    net.silent.add(1)
    steps = [out for _, s, out in net.run(0.0, 10.0) if s == 2]
    assert all(o.mode == "alone" and o.rate == 1.0 for o in steps)  # it can keep its schedule
    assert tau_of(steps[-1], T + 10.0) == pytest.approx(T + 10.0)  # the plan's own clock
    net.silent.clear()
    list(net.run(10.0, 14.0))
    assert net.last[2].mode == "following" and net.last[2].state.leader == 1


def test_a_leader_restarted_mid_flight_takes_up_the_clock_its_peers_follow():
    net = Net([1, 2], [0.0, 0.5], deficits={2: 6.0})
    list(net.run(0.0, 30.0))
    lag = T + 30.0 - tau_of(net.last[2], T + 30.0)
    assert lag > 1.0  # the clock has slowed: a fresh start would lose this
    net.states[1] = share.ShareState(1)  # the daemon restarted: nothing remembered
    list(net.run(30.0, 32.0))
    assert T + 32.0 - tau_of(net.last[1], T + 32.0) == pytest.approx(
        lag + 2.0 * (1 - net.last[1].rate), abs=0.3
    )


def test_a_vehicle_past_b_hands_the_lead_on_at_once():
    net = Net([1, 2], [0.0, 0.5])
    list(net.run(0.0, 5.0))
    net.silent.add(1)
    net.sent.append((T + 5.1, inputs(1, T + 5.1, in_flight=False, active=False)))
    list(net.run(5.0, 7.0))
    assert net.last[2].mode == "leading"  # 2 s later, not after the 5 s timeout
