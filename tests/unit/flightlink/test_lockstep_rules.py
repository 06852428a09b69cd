"""The lockstep protocol's rules (flightlink/lockstep.py) and its wire messages, against hand-worked cases."""
import pytest

from flightlink.lockstep import Barrier, FrameGate, leader_for_frame, ms_of, paced_grant_us
from flightlink.wire import ClockGrant, FrameDone, Reached, WireError, encode

pytestmark = pytest.mark.unit


def joined_gate() -> FrameGate:
    g = FrameGate(agent_alive=True)
    g.answer(0, None)               # the agent's first FrameDone joins it
    return g


def test_a_vehicle_steps_freely_until_the_frame_instant_plus_the_delay():
    """GIVEN telemetry of frame 10 ms sent, delay 2 ms
    THEN steps from 10 and 11 ms go on; the step from 12 ms waits for the answer."""
    g = joined_gate()
    g.sent(10, 2)
    assert g.blocking(10, -1) is None and g.blocking(11, -1) is None
    assert g.blocking(12, -1) == (10, "answer")


def test_an_answer_with_a_setpoint_waits_for_that_setpoint_to_be_read():
    """GIVEN FrameDone(10, setpoint 12) WHEN only an older setpoint was read THEN it still waits;
    once the setpoint of 12 ms is read the frame is resolved and forgotten."""
    g = joined_gate()
    g.sent(10, 2)
    g.answer(10, 12)
    assert g.blocking(12, 2) == (10, "setpoint")
    assert g.blocking(12, 12) is None
    assert g.pending == {} and g.answers == {}


def test_an_idle_answer_resolves_at_once():
    g = joined_gate()
    g.sent(10, 2)
    g.answer(10, None)
    assert g.blocking(12, -1) is None


def test_frames_sent_before_the_agent_joined_or_after_it_died_are_never_waited_for():
    """GIVEN an agent alive but silent so far (its vehicle's link partner may be someone else)
    THEN a frame sent is not waited for; after it joined frames are; when it dies, none are."""
    g = FrameGate(agent_alive=True)
    g.sent(10, 2)
    assert g.blocking(50, -1) is None
    g.answer(10, None)
    g.sent(20, 2)
    assert g.blocking(22, -1) == (20, "answer")
    g.agent_gone()
    assert g.blocking(22, -1) is None
    g.sent(30, 2)
    assert g.blocking(40, -1) is None


def test_a_setpoint_on_the_agent_link_answers_its_frame_without_a_frame_done():
    """GIVEN frame 10 sent (delay 2 ms) and no FrameDone
    WHEN a setpoint of 12 ms is read from someone else THEN the step from 12 ms still waits;
    WHEN one of 11 ms is read on the agent's link THEN it waits (not this frame's answer);
    WHEN the agent's setpoint of 12 ms is read THEN the frame is answered and forgotten, and the
    FrameDone coming after it changes nothing."""
    g = joined_gate()
    g.sent(10, 2)
    assert g.blocking(12, 12, -1) == (10, "answer") and not g.answered(10, -1)
    assert g.blocking(12, 12, 11) == (10, "answer") and not g.answered(10, 11)
    assert g.answered(10, 12)
    assert g.blocking(12, 12, 12) is None
    assert g.pending == {} and g.answers == {}
    g.answer(10, 12)
    assert g.pending == {} and g.answers == {}


def test_an_agent_joins_on_its_first_setpoint_not_on_one_from_before_it_came():
    """GIVEN setpoints up to 500 ms read on the agent link before this agent's token came
    THEN its frames are not waited for on their account; once a setpoint of its own (612 ms)
    is read it has joined, as by a FrameDone, and the next frame is waited for."""
    g = FrameGate()
    g.alive(500)
    g.sent(600, 2, 500)
    assert not g.joined and g.pending == {}
    g.sent(610, 2, 612)
    assert g.joined and g.pending == {610: 612}
    g.sent(620, 2, 612)
    assert g.blocking(622, 612, 612) == (620, "answer")
    g.agent_gone()
    g.alive(612)
    g.sent(630, 2, 612)
    assert not g.joined and g.pending == {}


def test_a_lost_setpoint_is_given_up():
    g = joined_gate()
    g.sent(10, 2)
    g.answer(10, 12)
    g.give_up(10)
    assert g.blocking(12, -1) is None


def test_a_follower_answers_on_the_newest_leader_state_not_after_its_frame():
    """Leader states at 0, 10, 20 ms; the follower's frame 10 flies on 10; frame 15 (misaligned)
    waits until one at or after 15 is in (20), then flies on 10; a gone leader never blocks."""
    assert leader_for_frame([0, 10, 20], 10, False) == (True, 10)
    assert leader_for_frame([0, 10], 15, False) == (False, None)
    assert leader_for_frame([0, 10, 20], 15, False) == (True, 10)
    assert leader_for_frame([], 15, True) == (True, None)
    assert leader_for_frame([30], 15, False) == (True, None)


def test_the_barrier_waits_for_every_member_and_forgets_a_dead_one():
    b = Barrier(members={"uav0", "uav1"})
    assert b.grant(100_000) and not b.grant(50_000) and b.grant_us == 100_000 and b.seq == 1
    b.report("uav0", 100_000, None)
    assert not b.all_reached() and b.behind() == ["uav1"]
    b.report("uav9", 100_000, None)                   # not a member: ignored
    assert "uav9" not in b.reached
    b.drop("uav1")
    assert b.all_reached()


def test_a_paced_grant_follows_f_times_the_wall_clock_in_whole_frames_and_never_passes_the_target():
    """At speed 2, 0.123 s of wall after (sim 1 s, wall 5 s): 1 s + 0.246 s, floored to 10 ms -> 1.24 s."""
    assert paced_grant_us(10_000_000, 1_000_000, 5.0, 5.123, 2.0, 10_000) == 1_240_000
    assert paced_grant_us(1_100_000, 1_000_000, 5.0, 6.0, 2.0, 10_000) == 1_100_000
    assert paced_grant_us(7_000_000, 0, 0.0, 100.0, 0.0, 10_000) == 7_000_000     # max: the target at once


def test_times_round_to_the_nearest_ms_not_down():
    assert ms_of(0.009999999999999998) == 10 and ms_of(0.0125) in (12, 13) and ms_of(3.202) == 3202


@pytest.mark.parametrize("msg", [ClockGrant(3, 1_200_000, 2000, 1.7e9, 0.0), FrameDone("uav1", 120, 122),
                                 FrameDone("uav1", 120, None), Reached("uav2", 1_200_000, 3, "uav2's agent")])
def test_clock_messages_round_trip(msg):
    assert type(msg).decode(encode(msg)) == msg


@pytest.mark.parametrize("cls,payload,key", [
    (ClockGrant, b'{"schema":1,"seq":1,"until_us":-5,"link_delay_us":0,"epoch_unix_s":0,"speed":0}', "until_us"),
    (ClockGrant, b'{"schema":1,"seq":1,"until_us":5,"link_delay_us":0,"epoch_unix_s":0,"speed":1e9}', "speed"),
    (FrameDone, b'{"schema":1,"vehicle":"uav1","frame_ms":1.5,"setpoint_ms":null}', "frame_ms"),
    (FrameDone, b'{"schema":1,"vehicle":"","frame_ms":1,"setpoint_ms":null}', "vehicle"),
    (Reached, b'{"schema":1,"vehicle":"uav1","t_us":true,"grant_seq":1}', "t_us"),
])
def test_bad_clock_messages_are_refused_naming_the_field(cls, payload, key):
    with pytest.raises(WireError, match=key):
        cls.decode(payload)


def test_a_setpoint_for_a_later_instant_within_the_link_delay_waits_for_it_and_others_fly_at_once():
    """Window 2 ms at t = 100 ms: a setpoint for 102 ms waits until 102; one for 100 (now), one for
    103 (beyond the delay: another client's clock) and one for 90 are not held."""
    from types import SimpleNamespace

    from sitl.mav.deferral import Deferral
    d = Deferral(window_ms=2)
    sp = {ms: SimpleNamespace(time_boot_ms=ms) for ms in (90, 100, 101, 102, 103)}
    assert [d.hold(sp[ms], 100) for ms in (90, 100, 103)] == [False, False, False]
    assert d.hold(sp[101], 100) and d.hold(sp[102], 100)
    assert list(d.due(100)) == []
    assert [m.time_boot_ms for m in d.due(101)] == [101]
    assert [m.time_boot_ms for m in d.due(105)] == [102] and list(d.due(200)) == []
