"""One vehicle's time keeper: telemetry in, the DO_CHANGE_SPEED airspeed out (pure).

It joins :mod:`.progress` and :mod:`.speed_law` behind the daemon's ``TimeKeeper`` seam
(``initial()`` / ``step(state, telemetry, t_s)``; ``telemetry`` is anything with the fields of
``daemon.timekeeper.Telemetry``). Each step:

1. where the vehicle is, from its current mission item (MISSION_CURRENT, the last one seen if
   the sample has none) against the route's waypoints (``route``): flying to A or before (the
   hold, the run-in) nothing is commanded, whatever the clock says; past B (its current item is
   the end loiter or beyond) the keeper is done (sticky) and the end flies the mission's speed;
   on the route (A passed, B not) it acts, also before T0 (a vehicle that passed A early is
   ahead, its planned position extrapolated back from A at the planned speed there). Without
   ``route`` or any item seen: nothing before T0 (``t_s < 0``), nothing after the estimate
   reached B;
2. progress along the planned path from the reported latitude/longitude: on the route, within
   the part between the waypoint before the current item and that item (widened by
   ``segment_slack_m`` for the autopilot's early switch at the acceptance radius), around the
   previous estimate once located. So a vehicle is found wherever it is on its route (a cold start,
   after a daemon restart, or far ahead of or behind its schedule). Without the item: around the
   previous estimate, on a cold start around the planned position with a wide window
   (``cold_window_m``);
3. the speed law's command (true airspeed, inside the aircraft's range ``[tas_min, tas_max]``
   by the law's saturation) against the schedule ``s_planned(t_s)``, its feed-forward the
   mission's speed stretch in force as issued (:meth:`ScheduleKeeper.feed_forward_ms`), with the reported airspeed
   converted to TAS (ArduPlane's VFR_HUD airspeed is EAS, like its demand); where the vehicle
   reports its wind (WIND), the wind's part of the deficit is taken at the path's heading where
   the command will act (:mod:`.wind_feed`: a turn through the wind is fed forward, not lagged);
4. the command converted to the autopilot's convention
   (:func:`clotho_mission.mission.airspeed.commanded_airspeed_ms`: EAS at the vehicle's altitude
   AMSL, ISA or ISA + dT from the site temperature) to 0.01 m/s, or None inside the law's
   deadband.

It refuses rather than guesses: a sample without a position, ground velocity or airspeed, or a
position farther than ``max_offset_m`` from the planned path (the estimate would be meaningless)
gives no command, and the last one stays in force. When the vehicle passes a DO_CHANGE_SPEED item
of its own mission (``mission_seq`` crosses one), the autopilot's demand was just overwritten, so
the deadband is reset and the next step re-sends. MISSION_CURRENT comes once a second (ArduPlane's
stream), so that re-send came 1-2 s after the item: enough, when the keeper held an aircraft well
below its items' speeds, for each item to undo it (SITL, 10-aircraft corridor into 10 m/s: items
every 2 s, the keeper at its 10.8 m/s floor, the aircraft flying 12-22 m/s and 60 m ahead).
:meth:`ScheduleKeeper.on_item_reached` answers MISSION_ITEM_REACHED, which ArduPlane sends the
moment an item completes (for a speed item, the DO_CHANGE_SPEED itself: it runs in its
waypoint's update and overwrites that one's pending message): the last command again, at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from clotho_mission.control import progress, speed_law, wind_feed
from clotho_mission.control.runin import RunInLine
from clotho_mission.mission.airspeed import commanded_airspeed_ms, true_airspeed_ms
from clotho_mission.mission.values import SpeedSchedule
from clotho_mission.scenario.model import WindBand
from clotho_mission.timing.trajectory import Trajectory

#: the resolution of the commanded airspeed (m/s): ArduPlane keeps it in cm/s
RESOLUTION_MS = 0.01


@dataclass(frozen=True, eq=False)
class KeeperState:
    """The keeper's memory: the law's state, the last progress estimate (NaN: not located yet),
    the last mission item seen (-1: none), whether B is passed, the last schedule error, the
    run-in's reference speed (set where the aircraft joined its line: control.runin), and
    the lowest airspeed the law allowed itself (the range's, or wind + margin)."""

    law: speed_law.SpeedLawState
    s_m: float = math.nan
    seq: int = -1
    done: bool = False
    error_m: float = math.nan
    saturated: bool = False
    runin_ms: float = math.nan  # the run-in's reference speed, set on joining its line
    floor_ms: float = math.nan  # the law's lowest TAS at the last step (raised by the wind)
    command_ms: float = math.nan  # the last airspeed returned to send (autopilot convention)
    #: the along-path ground speeds its floor and top give at the last step (speed_law.
    #: ground_speed_bounds_ms): what the fleet clock may ask of it
    ground_min_ms: float = math.nan
    ground_max_ms: float = math.nan
    #: the last wind the vehicle reported (WIND: m/s, compass from) and its host time (s)
    wind: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class RouteItems:
    """The route's NAV_WAYPOINT items, A first and B last: their seqs (as uploaded) and their arc
    lengths on the planned path (progress.waypoint_arcs_m)."""

    seqs: tuple[int, ...]
    s_m: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.seqs) < 2 or len(self.seqs) != len(self.s_m):
            raise ValueError("RouteItems: need A and B, one arc length per seq")
        if list(self.seqs) != sorted(set(self.seqs)):
            raise ValueError("RouteItems: seqs must increase")

    def where(self, seq: int) -> str:
        """Where item ``seq`` is: "before" A (flying to A, or earlier), "on" the route (A..B) or
        "after" B."""
        if seq <= self.seqs[0]:
            return "before"
        return "after" if seq > self.seqs[-1] else "on"

    def segment_m(self, seq: int) -> tuple[float, float]:
        """The arc lengths of the waypoint passed last and the one flown to, for an item on the
        route (a DO item between waypoints: the waypoint after it is the one flown to)."""
        k = next(i for i, q in enumerate(self.seqs) if q >= seq)
        return self.s_m[k - 1], self.s_m[k]


#: how long (host s) the last reported wind stands in for a sample that has none: ArduPlane's
#: WIND and its position come on separate streams, and 1-1.5 % of the SITL keepers' samples had
#: a position but no WIND (the wind floor and the wind feed then dropped out for that step)
WIND_HOLD_S = 5.0


def _wind(
    last: tuple[float, float, float] | None, tel: Any
) -> tuple[float, float, float] | None:
    """(speed m/s, from deg or NaN, host time) of the sample's WIND, or the last one for up to
    :data:`WIND_HOLD_S`; None when neither."""
    if tel.wind_speed_ms is not None:
        from_deg = math.nan if tel.wind_from_deg is None else float(tel.wind_from_deg)
        return float(tel.wind_speed_ms), from_deg, float(tel.t_utc_s)
    if last is not None and 0.0 <= float(tel.t_utc_s) - last[2] <= WIND_HOLD_S:
        return last
    return None


def _runin_speed_ms(s_m: float, t_s: float, along_ms: float) -> float:
    """The run-in reference's speed, fixed where the aircraft joins the line ``-s_m`` short of A
    at plan time ``t_s`` (< 0 before T0): the one speed that reaches A at T0 from there. Not the
    speed it joined with: just out of the turn it is still gaining speed along the line (SITL, 10
    m/s from 180: 22 m/s at the join, 27 m/s steady), and a reference at that pace put it 1.8 s
    early before the slow-down took hold. Within 0.5..1.5 x the measured speed (a join near A,
    or after T0, leaves no time to divide by: then the measured speed, and the error shows)."""
    along = max(along_ms, 1.0)
    if t_s > -1.0:
        return along
    return min(max(s_m / t_s, 0.5 * along), 1.5 * along)


@dataclass(frozen=True, eq=False)
class ScheduleKeeper:
    """The time keeper of one vehicle over its planned path and trajectory (see the module doc).

    ``frame`` takes WGS84 to the plan's ENU (geo.frame.EnuFrame); ``home_amsl_m`` is the
    elevation the vehicle's relative altitude counts from (the plan's origin), ``altitude_m`` the
    planned altitude above it (used when the telemetry has none); ``temperature_c`` the site's
    temperature measured there (None: ISA). ``speed_item_seqs`` are the seqs of the mission's
    DO_CHANGE_SPEED items; ``route`` the route's waypoints (None: the item is not used);
    ``runin`` the line from the hold centre to A (None: nothing is commanded before A);
    ``speed_schedule`` the mission's speed stretches as issued, which the law feeds forward (None:
    the trajectory's speed).
    """

    track: progress.PathTrack
    trajectory: Trajectory
    frame: progress.ToEnu
    params: speed_law.SpeedLawParams
    autopilot: str
    home_amsl_m: float
    altitude_m: float
    temperature_c: float | None = None
    speed_item_seqs: frozenset[int] = field(default_factory=frozenset)
    route: RouteItems | None = None
    runin: RunInLine | None = None
    speed_schedule: SpeedSchedule | None = None
    cold_window_m: float = 400.0
    segment_slack_m: float = 100.0
    max_offset_m: float = 150.0
    finish_m: float = 1.0

    def initial(self) -> KeeperState:
        return KeeperState(speed_law.SpeedLawState.initial(1))

    def _tas(self, commanded_ms: float, alt_amsl_m: float) -> float:
        return float(
            true_airspeed_ms(
                commanded_ms, self.autopilot, alt_amsl_m, self.temperature_c,
                temperature_alt_amsl_m=self.home_amsl_m,
            )
        )  # fmt: skip

    def step(
        self, state: KeeperState, telemetry: Any, t_s: float, rate: float = 1.0
    ) -> tuple[KeeperState, float | None]:
        """The next state and the airspeed to send (autopilot convention), or None.

        ``t_s`` is the vehicle's schedule time; ``rate`` how fast that runs against the vehicle's
        own clock (a shared fleet clock, control.fleet_clock: the reference moves at rate x the
        planned speed; 1 = the plan's own time)."""
        if state.done:
            return state, None
        tel = telemetry
        seq = state.seq if tel.mission_seq is None else int(tel.mission_seq)
        where = None if self.route is None or seq < 0 else self.route.where(seq)
        if where == "after":
            return replace(state, seq=seq, done=True, error_m=math.nan), None
        released = self.route is not None and seq == self.route.seqs[0]
        if (where == "before" and not (released and self.runin is not None)) or (
            where is None and t_s < 0
        ):
            return replace(state, seq=seq), None
        needed = (tel.lat_deg, tel.lon_deg, tel.vn_ms, tel.ve_ms, tel.airspeed_ms)
        if any(x is None or not math.isfinite(x) for x in needed):
            return state, None
        up = self.altitude_m if tel.alt_rel_m is None else float(tel.alt_rel_m)
        alt_amsl = self.home_amsl_m + up
        if where == "before":  # released, flying to A: only on the run-in's line
            assert self.runin is not None
            e, n, _ = self.frame.to_enu(tel.lat_deg, tel.lon_deg, alt_amsl)
            on_line = self.runin.locate(float(e), float(n), float(tel.ve_ms), float(tel.vn_ms))
            if on_line is None:
                return replace(state, seq=seq, error_m=math.nan), None
            s, along = on_line
            # the reference: from where it joined the line to A at T0 at one speed (no error
            # to close at the join; the route's reference takes over at A), once the release's
            # speed change has taken effect
            runin_ms = state.runin_ms
            if not math.isfinite(runin_ms):
                if not self.runin.settled(float(tel.airspeed_ms)):
                    return replace(state, seq=seq, error_m=math.nan), None
                runin_ms = _runin_speed_ms(s, t_s, along)
            s_ref, v_ref = runin_ms * t_s, runin_ms
            v_plan: float | None = None  # a line at one speed: nothing to predict against
        else:
            est = self._locate(state, seq, where, tel, t_s, alt_amsl)
            if float(est.offset_m[0]) > self.max_offset_m:
                return state, None
            s = float(est.s_m[0])
            if s >= self.track.length_m - self.finish_m:
                return replace(state, s_m=s, seq=seq, done=True, error_m=math.nan), None
            along = float(est.along(tel.ve_ms, tel.vn_ms)[0])
            runin_ms = state.runin_ms
            (s_ref, v_plan), v_ref = self.reference(t_s), self.feed_forward_ms(t_s)

        law = state.law
        if state.seq >= 0 and seq > state.seq:
            passed = any(state.seq < k <= seq for k in self.speed_item_seqs)
            if passed:
                law = speed_law.forget_sent(law, True)
        tas = self._tas(float(tel.airspeed_ms), alt_amsl)
        v_ref *= rate
        wind = _wind(state.wind, tel)
        wind_ms = None if wind is None else wind[0]
        model_now = model_ahead = gain = None
        if where != "before" and wind is not None and math.isfinite(wind[1]):
            wind_en = WindBand(wind[0], wind[1]).vector_ms
            model_now, model_ahead, gain = wind_feed.model_deficits_ms(
                self.track, s, tas, s_ref, v_ref, wind_en
            )
        out = speed_law.step(
            self.params,
            law,
            speed_law.Measurement(s, along, tas, wind_ms, model_now),
            speed_law.Reference(
                s_ref, v_ref, None if v_plan is None else v_plan * rate, model_ahead, gain
            ),
            t_s,
        )
        g_min, g_max = speed_law.ground_speed_bounds_ms(
            self.params, tas, out.state.deficit_ms[0], wind_ms
        )
        new = KeeperState(
            out.state, s, seq, False, float(out.error_m[0]), bool(out.saturated[0]), runin_ms,
            float(out.floor_ms[0]), state.command_ms, float(g_min), float(g_max), wind,
        )  # fmt: skip
        value = float(out.send_ms[0])
        if not math.isfinite(value):
            return new, None
        lo, hi, sent = (
            float(
                commanded_airspeed_ms(
                    x, self.autopilot, alt_amsl, self.temperature_c,
                    temperature_alt_amsl_m=self.home_amsl_m,
                )
            )
            for x in (self.params.tas_min_ms, self.params.tas_max_ms, value)
        )  # fmt: skip
        # to 0.01 m/s, and the bounds rounded inwards: a value at the bound stays inside it after
        # COMMAND_LONG's float32 and the autopilot's own conversion (an airspeed outside its
        # range is ignored, not clipped)
        step = RESOLUTION_MS
        low, high = math.ceil(lo / step) * step, math.floor(hi / step) * step
        command = min(max(round(sent / step) * step, low), high)
        return replace(new, command_ms=command), command

    def on_item_reached(
        self, state: KeeperState, reached_seq: int
    ) -> tuple[KeeperState, float | None]:
        """The vehicle completed its mission item ``reached_seq`` (MISSION_ITEM_REACHED): when it
        is a DO_CHANGE_SPEED of the route, or one follows it, the autopilot's airspeed demand was
        just set to the mission's own; while this keeper is keeping the route (A reached, B not, a
        command returned before) that command is returned again, to send at once, and the
        state moves on to the next waypoint so that the next step does not send it a third time.
        None otherwise (nothing to undo: the state unchanged)."""
        route = self.route
        if route is None or state.done or not math.isfinite(state.command_ms):
            return state, None
        if not route.seqs[0] <= reached_seq < route.seqs[-1]:
            return state, None
        following = min(q for q in route.seqs if q > reached_seq)
        # ArduPlane reports the DO_CHANGE_SPEED itself (it completes right after its waypoint,
        # and one channel holds one pending MISSION_ITEM_REACHED: the waypoint's is overwritten)
        if not any(reached_seq <= k < following for k in self.speed_item_seqs):
            return state, None
        return replace(state, seq=max(state.seq, following)), state.command_ms

    def reference_speed_ms(self, state: KeeperState, t_s: float) -> float:
        """How fast the vehicle's reference moves at plan time ``t_s`` (m/s, at rate 1): on the
        run-in (kept there, before A) the run-in's reference speed (from the join to A at T0),
        else the plan's."""
        if math.isfinite(state.runin_ms) and math.isfinite(state.s_m) and state.s_m < 0.0:
            return state.runin_ms
        return self.reference(t_s)[1]

    def ground_bounds_ms(self, state: KeeperState) -> tuple[float, float]:
        """The along-path ground speeds (slowest, fastest) the fleet clock may ask of this
        vehicle: the last step's (:func:`~clotho_mission.control.speed_law.
        ground_speed_bounds_ms`), or the airspeed range itself before its first step."""
        lo, hi = state.ground_min_ms, state.ground_max_ms
        if not (math.isfinite(lo) and math.isfinite(hi)):
            return self.params.tas_min_ms, self.params.tas_max_ms
        return lo, hi

    def feed_forward_ms(self, t_s: float) -> float:
        """The speed along the path the law feeds forward at plan time ``t_s`` (rate 1): the
        mission's stretch in force as issued (``speed_schedule``: led by the airframe's response,
        so a re-sent command agrees with the item it follows), else the plan's own speed."""
        if self.speed_schedule is None:
            return self.reference(t_s)[1]
        return float(self.speed_schedule.speed_at(t_s))

    def reference(self, t_s: float) -> tuple[float, float]:
        """The planned (s, ds/dt) at plan time ``t_s``; before T0 (a vehicle already past A)
        extrapolated back from A at the planned speed there."""
        if t_s < 0:
            v0 = float(self.trajectory.v_at(0.0))
            return v0 * t_s, v0
        return float(self.trajectory.s_at(t_s)), float(self.trajectory.v_at(t_s))

    def _locate(
        self, state: KeeperState, seq: int, where: str | None, tel: Any, t_s: float, alt_amsl: float
    ) -> progress.Progress:
        track = self.track
        if where == "on" and self.route is not None:
            lo, hi = self.route.segment_m(seq)
            lo, hi = lo - self.segment_slack_m, hi + self.segment_slack_m
            if math.isfinite(state.s_m):  # around the last estimate, inside the segment
                lo, hi = max(lo, state.s_m - track.back_m), min(hi, state.s_m + track.ahead_m)
                if hi <= lo:  # the last estimate is off this part: the whole part
                    lo, hi = self.route.segment_m(seq)
                    lo, hi = lo - self.segment_slack_m, hi + self.segment_slack_m
            window = replace(track, back_m=0.0, ahead_m=max(hi - lo, 1e-3))
            return progress.estimate_latlon(
                window, self.frame, tel.lat_deg, tel.lon_deg, lo, alt_amsl
            )
        s_prev = state.s_m
        if not math.isfinite(s_prev):
            track = replace(track, back_m=self.cold_window_m, ahead_m=self.cold_window_m)
            s_prev = float(self.trajectory.s_at(max(t_s, 0.0)))
        return progress.estimate_latlon(
            track, self.frame, tel.lat_deg, tel.lon_deg, s_prev, alt_amsl
        )
