"""Guidance state machine: every transition, hysteresis, operator override latch, retries, stand-on."""

from __future__ import annotations

import math

import pytest

from service.decision.types import Action, Decision, Encounter, Role, Side, TargetAssessment
from service.guidance import (
    MAV_CMD_DO_SET_MODE, MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, CommandAck, DecisionMade, Guidance,
    GuidanceSettings, Heartbeat, SetMode, ShutdownRequested, State, StatusText, Tick, VelocitySetpoint,
    describe,
)

AUTO, GUIDED, MANUAL, HOLD, RTL = 10, 15, 0, 4, 11


def assess(tid="mmsi:123", *, risk=True, tcpa=60.0, enc=Encounter.HEAD_ON, role=Role.GIVE_WAY,
           binding=True, rng=500.0, in_cone=None):
    return TargetAssessment(tid, enc, role, Side.PORT, rng, 0.0, 0.0, 20.0, tcpa, risk,
                            risk if in_cone is None else in_cone, binding)


def dec(action=Action.AVOID, course_deg=35.0, speed=5.0, assessments=None, dcourse_deg=35.0):
    if assessments is None:
        assessments = (assess(),) if action is not Action.KEEP else ()
    return Decision(action, math.radians(course_deg), speed, math.radians(dcourse_deg), 0.0, 1.0,
                    action is not Action.EMERGENCY, tuple(assessments))


def keep_past(tid="mmsi:123"):
    """No risk, target past CPA and opening."""
    return dec(Action.KEEP, 0.0, 5.0, (assess(tid, risk=False, tcpa=-30.0, binding=False),), 0.0)


class Harness:
    def __init__(self, **kw):
        kw.setdefault("clear_cycles", 3)
        kw.setdefault("clear_time_s", 1.0)
        kw.setdefault("mode_timeout_s", 1.0)
        kw.setdefault("mode_retries", 2)
        self.g = Guidance(GuidanceSettings(**kw))
        self.t = 0.0
        self.wall = 100.0
        self.mode = AUTO
        self.armed = True

    def ev(self, e):
        return self.g.handle(e)

    def hb(self, mode=None, armed=None):
        if mode is not None:
            self.mode = mode
        if armed is not None:
            self.armed = armed
        return self.ev(Heartbeat(self.t, self.wall, self.mode, self.armed))

    def decide(self, d, dt=0.2):
        self.t += dt
        self.wall += dt
        return self.ev(DecisionMade(self.t, self.wall, d))

    def ack(self, result=MAV_RESULT_ACCEPTED, command=MAV_CMD_DO_SET_MODE):
        return self.ev(CommandAck(self.t, self.wall, command, result))

    def tick(self, dt=0.05, dwall=None):
        self.t += dt
        self.wall += dt if dwall is None else dwall
        return self.ev(Tick(self.t, self.wall))

    def engage(self):
        """TRANSIT -> AVOID with a confirmed GUIDED."""
        assert self.g.state is State.TRANSIT
        out = self.decide(dec())
        assert [c for c in out if isinstance(c, SetMode)] == [SetMode(GUIDED, "GUIDED", 1)]
        self.ack()
        out = self.hb(GUIDED)
        assert self.g.state is State.AVOID
        return out


def of(cmds, kind):
    return [c for c in cmds if isinstance(c, kind)]


def transit():
    h = Harness()
    out = h.hb(AUTO, True)
    assert h.g.state is State.TRANSIT
    assert of(out, StatusText)[0].text == "COLAV: active, watching in AUTO"
    return h


def test_standby_until_armed_in_engage_mode():
    h = Harness()
    assert h.g.state is State.STANDBY
    h.hb(AUTO, False)
    assert h.g.state is State.STANDBY and h.g.reason == "disarmed"
    h.hb(MANUAL, True)
    assert h.g.state is State.STANDBY
    # no takeover from standby, whatever the decision
    assert of(h.decide(dec()), SetMode) == []
    h.hb(AUTO, True)
    assert h.g.state is State.TRANSIT


def test_require_armed_off():
    h = Harness(require_armed=False)
    h.hb(AUTO, False)
    assert h.g.state is State.TRANSIT


def test_transit_to_standby_on_mode_or_disarm():
    h = transit()
    out = h.hb(HOLD)
    assert h.g.state is State.STANDBY
    assert of(out, StatusText)[0].text == "COLAV: standby (mode HOLD)"
    h.hb(AUTO)
    h.hb(armed=False)
    assert h.g.state is State.STANDBY and h.g.reason == "disarmed"


def test_keep_and_stand_on_never_take_over():
    h = transit()
    assert h.decide(dec(Action.KEEP)) == []
    so = dec(Action.STAND_ON, 0.0, 5.0,
             (assess(enc=Encounter.CROSSING_STAND_ON, role=Role.STAND_ON),), 0.0)
    out = h.decide(so)
    assert of(out, SetMode) == []
    assert of(out, StatusText)[0].text == "COLAV: stand-on MMSI 123, keep course"
    assert h.g.state is State.TRANSIT
    assert h.g.status()["stand_on"] == ["mmsi:123"]
    assert h.g.status()["reason"].startswith("stand-on MMSI 123")
    assert h.decide(so) == []  # said once, not every cycle
    assert h.g.stats.stand_on_cycles == 2
    h.decide(dec(Action.KEEP))
    assert h.g.status()["stand_on"] == [] and h.g.reason == "watching in AUTO"


def test_engage_confirmed_by_ack_then_heartbeat():
    h = transit()
    out = h.decide(dec())
    assert h.g.state is State.ENGAGING
    assert of(out, SetMode) == [SetMode(GUIDED, "GUIDED", 1)]
    assert of(out, StatusText)[0].text == "COLAV: give-way head-on MMSI 123, alter 035"
    assert h.g.prior_mode == AUTO
    assert h.ack() == []                  # ACK alone is not enough
    assert h.g.state is State.ENGAGING
    out = h.hb(GUIDED)
    assert h.g.state is State.AVOID
    assert of(out, StatusText)[0].text == "COLAV: GUIDED, steering 035 at 5.0 m/s"
    sp = of(out, VelocitySetpoint)
    assert sp == [VelocitySetpoint(math.radians(35.0), 5.0)]


def test_engage_confirmed_by_heartbeat_then_ack():
    h = transit()
    h.decide(dec())
    h.hb(GUIDED)
    assert h.g.state is State.ENGAGING
    h.ack()
    assert h.g.state is State.AVOID


def test_engage_ack_lost_heartbeat_accepted_on_timeout():
    h = transit()
    h.decide(dec())
    h.hb(GUIDED)
    h.tick(dwall=1.1)
    assert h.g.state is State.AVOID
    assert h.g.stats.acks_missing == 1


def test_engage_retries_on_timeout_then_fails_with_backoff():
    h = transit()
    h.decide(dec())
    out = h.tick(dwall=1.1)
    assert of(out, SetMode) == [SetMode(GUIDED, "GUIDED", 2)]
    out = h.tick(dwall=1.1)
    assert of(out, SetMode) == [SetMode(GUIDED, "GUIDED", 3)]
    out = h.tick(dwall=1.1)
    assert of(out, SetMode) == []
    assert h.g.state is State.TRANSIT
    txt = of(out, StatusText)[0]
    assert txt.text == "COLAV: GUIDED refused, avoid manually!" and txt.severity == 2
    assert h.g.stats.mode_failures == 1 and h.g.stats.mode_retries == 2
    # backoff: no new takeover attempt for engage_backoff_s (5 s default) of autopilot time
    assert of(h.decide(dec(), dt=1.0), SetMode) == []
    assert of(h.decide(dec(), dt=5.0), SetMode) != []


def test_engage_denied_ack_retries_immediately():
    h = transit()
    h.decide(dec())
    out = h.ack(MAV_RESULT_DENIED)
    assert of(out, SetMode) == [SetMode(GUIDED, "GUIDED", 2)]
    h.ack(MAV_RESULT_ACCEPTED)
    h.hb(GUIDED)
    assert h.g.state is State.AVOID


def test_ack_of_other_command_ignored():
    h = transit()
    h.decide(dec())
    h.ack(MAV_RESULT_ACCEPTED, command=511)
    h.hb(GUIDED)
    assert h.g.state is State.ENGAGING


def test_engage_cycles_required():
    h = Harness(engage_cycles=3)
    h.hb(AUTO, True)
    assert of(h.decide(dec()), SetMode) == []
    assert of(h.decide(dec()), SetMode) == []
    h.decide(dec(Action.KEEP))  # streak broken
    assert of(h.decide(dec()), SetMode) == []
    assert of(h.decide(dec()), SetMode) == []
    assert of(h.decide(dec()), SetMode) != []


def test_avoid_streams_setpoints_at_rate_in_autopilot_time():
    h = transit()
    h.engage()
    n = 0
    for _ in range(40):          # 40 ticks x 0.05 s = 2 s of autopilot time
        n += len(of(h.tick(0.05, dwall=0.001), VelocitySetpoint))
    assert n == 8                # 4 Hz (period 0.25 s), independent of wall time
    # every new decision is sent at once (re-plan, Fig 7)
    out = h.decide(dec(course_deg=50.0), dt=0.01)
    assert of(out, VelocitySetpoint) == [VelocitySetpoint(math.radians(50.0), 5.0)]


def test_emergency_commands():
    h = transit()
    out = h.decide(dec(Action.EMERGENCY, course_deg=80.0))
    assert of(out, SetMode) and of(out, StatusText)[0].severity == 2
    assert of(out, StatusText)[0].text.startswith("COLAV: EMERGENCY")
    h.ack()
    out = h.hb(GUIDED)
    assert of(out, VelocitySetpoint)[0].course_rad == pytest.approx(math.radians(80.0))


def test_resume_hysteresis_cycles_and_time():
    h = transit()
    h.engage()
    # clear but the target is still approaching: not clear
    approach = dec(Action.KEEP, 0, 5, (assess(risk=False, tcpa=20.0, binding=False),), 0)
    for _ in range(10):
        assert of(h.decide(approach), SetMode) == []
    assert h.g.state is State.AVOID
    # past CPA and opening: needs 3 cycles AND 1.0 s
    assert of(h.decide(keep_past(), dt=0.1), SetMode) == []
    assert of(h.decide(keep_past(), dt=0.1), SetMode) == []
    assert of(h.decide(keep_past(), dt=0.1), SetMode) == []    # 3 cycles but only 0.2 s
    # a threat in between resets the count
    h.decide(dec())
    for _ in range(3):
        assert of(h.decide(keep_past(), dt=0.2), SetMode) == []
    assert h.g.state is State.AVOID
    out = []
    for _ in range(6):
        out = h.decide(keep_past(), dt=0.2)
        if of(out, SetMode):
            break
    assert of(out, SetMode) == [SetMode(AUTO, "AUTO", 1)]
    assert h.g.state is State.RESUMING
    assert of(out, StatusText)[0].text == "COLAV: clear, resuming AUTO"
    # no setpoints while resuming
    assert of(h.tick(0.5), VelocitySetpoint) == []
    h.ack()
    out = h.hb(AUTO)
    assert h.g.state is State.TRANSIT
    assert of(out, StatusText)[0].text == "COLAV: resumed AUTO"
    assert h.g.stats.resumes == 1


def test_new_threat_in_episode_must_also_clear():
    h = transit()
    h.engage()
    both = dec(Action.AVOID, assessments=(assess("mmsi:1"), assess("mmsi:2", binding=False)))
    h.decide(both)
    only1_past = dec(Action.KEEP, 0, 5, (assess("mmsi:1", risk=False, tcpa=-5, binding=False),
                                          assess("mmsi:2", risk=False, tcpa=10, binding=False)), 0)
    for _ in range(20):
        assert of(h.decide(only1_past, dt=0.5), SetMode) == []
    # a target whose track was dropped counts as clear
    gone = dec(Action.KEEP, 0, 5, (assess("mmsi:1", risk=False, tcpa=-5, binding=False),), 0)
    got = False
    for _ in range(20):
        if of(h.decide(gone, dt=0.5), SetMode):
            got = True
            break
    assert got


def _resume(h):
    for _ in range(30):
        if of(h.decide(keep_past(), dt=0.5), SetMode):
            break
    assert h.g.state is State.RESUMING
    h.ack()
    h.hb(AUTO)
    assert h.g.state is State.TRANSIT


def test_reengage_needs_a_real_threat():
    h = transit()
    h.engage()
    _resume(h)
    # one noisy threat cycle does not re-engage (reengage_cycles = 2 by default)
    assert of(h.decide(dec()), SetMode) == []
    h.decide(keep_past())
    assert of(h.decide(dec()), SetMode) == []
    assert of(h.decide(dec()), SetMode) == [SetMode(GUIDED, "GUIDED", 1)]


def test_resume_retries_then_fails_to_override():
    h = transit()
    h.engage()
    for _ in range(30):
        if of(h.decide(keep_past(), dt=0.5), SetMode):
            break
    assert h.g.state is State.RESUMING
    out = h.ack(MAV_RESULT_DENIED)
    assert of(out, SetMode) == [SetMode(AUTO, "AUTO", 2)]
    out = h.tick(dwall=1.5)
    assert of(out, SetMode) == [SetMode(AUTO, "AUTO", 3)]
    out = h.tick(dwall=1.5)
    assert h.g.state is State.OVERRIDE
    assert of(out, StatusText)[0].text == "COLAV: resume AUTO failed, take control"


@pytest.mark.parametrize("stage", ["engaging", "avoid", "resuming"])
@pytest.mark.parametrize("operator_mode", [MANUAL, HOLD, RTL])
def test_operator_override_latches(stage, operator_mode):
    h = transit()
    if stage == "engaging":
        h.decide(dec())
    else:
        h.engage()
        if stage == "resuming":
            for _ in range(30):
                if of(h.decide(keep_past(), dt=0.5), SetMode):
                    break
            assert h.g.state is State.RESUMING
    out = h.hb(operator_mode)
    assert h.g.state is State.OVERRIDE
    assert "standing down" in of(out, StatusText)[0].text
    # latched: no commands of any kind while the operator has it, whatever happens
    for _ in range(10):
        assert h.decide(dec()) == []
        assert h.tick(0.3, dwall=2.0) == []
        assert h.ack() == []
    # the operator puts it back in AUTO: watching again, and may engage
    h.hb(AUTO)
    assert h.g.state is State.TRANSIT
    assert of(h.decide(dec()), SetMode)


def test_operator_guided_is_not_ours():
    h = transit()
    h.hb(GUIDED)   # the operator flies GUIDED from the GCS: not an engage mode
    assert h.g.state is State.STANDBY
    assert h.decide(dec()) == []


def test_disarm_while_avoiding_stands_down():
    h = transit()
    h.engage()
    h.hb(GUIDED, armed=False)
    assert h.g.state is State.OVERRIDE
    assert h.tick(1.0) == []


def test_shutdown_hands_back_from_avoid():
    h = transit()
    h.engage()
    out = h.ev(ShutdownRequested(h.t, h.wall))
    assert of(out, SetMode) == [SetMode(AUTO, "AUTO", 1)]
    assert h.g.state is State.RESUMING and not h.g.handback_done
    assert h.decide(dec()) == []          # no more commanding
    h.ack()
    h.hb(AUTO)
    assert h.g.handback_done
    assert h.decide(dec()) == []          # never re-engages after shutdown


def test_shutdown_in_transit_is_immediate():
    h = transit()
    out = h.ev(ShutdownRequested(h.t, h.wall))
    assert of(out, SetMode) == [] and h.g.handback_done


def test_avoid_announces_new_primary_target():
    h = transit()
    h.engage()
    out = h.decide(dec(assessments=(assess("mmsi:777", enc=Encounter.CROSSING_GIVE_WAY),)))
    assert of(out, StatusText)[0].text == "COLAV: give-way crossing MMSI 777, alter 035"
    assert of(h.decide(dec(assessments=(assess("mmsi:777", enc=Encounter.CROSSING_GIVE_WAY),))),
              StatusText) == []


def test_describe_fits_statustext():
    long_id = dec(assessments=(assess("mmsi:123456789", enc=Encounter.OVERTAKING, role=Role.IN_EXTREMIS),))
    assert len(describe(long_id)) <= 50
    slow = Decision(Action.AVOID, 0.0, 2.5, 0.0, -2.5, 1.0, True, (assess(),))
    assert describe(slow) == "COLAV: give-way head-on MMSI 123, speed 2.5 m/s"


def test_settings_validation():
    with pytest.raises(ValueError):
        GuidanceSettings(setpoint_period_s=1.0)
    with pytest.raises(ValueError):
        GuidanceSettings(engage_modes=frozenset({15}))


def test_an_encounter_the_decision_still_remembers_is_not_clear():
    """With the decision core's memory, "past and clear" is its judgement (Rule 8(d)): a KEEP whose
    memory still holds an encounter does not hand back, even with every assessed target past its CPA
    and opening (as the stateless rule would have it); once the memory lets go, it does."""
    import dataclasses

    from service.decision.memory import EncounterMemory, TargetMemory

    h = transit()
    h.engage()
    held = EncounterMemory(10.0, (TargetMemory("mmsi:123", Encounter.HEAD_ON, Role.GIVE_WAY, -1, 1, 0.0, 10.0),))
    remembered = dataclasses.replace(keep_past(), memory=held)
    for _ in range(30):
        assert of(h.decide(remembered, dt=0.5), SetMode) == []
    assert h.g.state is State.AVOID
    released = dataclasses.replace(keep_past(), memory=EncounterMemory(20.0))
    out = []
    for _ in range(30):
        out = h.decide(released, dt=0.5)
        if of(out, SetMode):
            break
    assert of(out, SetMode) == [SetMode(AUTO, "AUTO", 1)]


def _snapshot(g):
    import copy
    return copy.deepcopy({k: getattr(g, k) for k in g.__dict__})


def test_tick_idle_means_a_tick_does_nothing():
    """``tick_idle`` (the service skips the Tick then): through TRANSIT, ENGAGING (a mode request
    pending), AVOID (setpoints repeated), RESUMING and a timed-out request, a Tick at an idle moment
    returns [] and leaves every attribute as it was; at the moments it is not idle, a Tick can act."""
    h = transit()
    seen = {True: 0, False: 0}

    def probe():
        idle = h.g.tick_idle
        seen[idle] += 1
        before = _snapshot(h.g)
        out = h.tick(0.05)
        if idle:
            assert out == []
            assert _snapshot(h.g) == before
        return out

    for _ in range(5):
        probe()
    h.decide(dec())                              # ENGAGING: a pending mode request (its timeout)
    assert not h.g.tick_idle
    for _ in range(30):                          # 1.5 s of ticks: the request times out, is retried
        probe()
    h.ack()
    h.hb(GUIDED)
    assert h.g.state is State.AVOID and not h.g.tick_idle
    for _ in range(20):
        probe()
    for _ in range(6):                            # clear: back towards AUTO
        h.decide(keep_past())
        probe()
    for _ in range(30):
        probe()
    assert seen[True] > 0 and seen[False] > 0
