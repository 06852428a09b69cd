"""The fast-path vehicles of a sitl process stepped in one C call (sitl/native/batch.py,
vehicle_fast_batch) against the same vehicles each stepping itself (Vehicle.step), bit for bit."""
import math
import random

import pytest

from flightlink.native import build as native_build
from flightlink.px4modes import Mode
from sitl.native.batch import FastBatch
from sitl.native.step import SOURCE
from sitl.vehicle.config import load_vehicle_config
from sitl.vehicle.vehicle import BATTERY_PERIOD_S, Vehicle
from sitl.vehicle.wind import WindState
from tests.unit.sitl.offboard_setpoints import deliver

pytestmark = [pytest.mark.unit, pytest.mark.native]
N = 6


def state_of(v: Vehicle):
    return (v.t, v.plant_state, v.reference, v.battery, v.commander.mode, v.commander.failsafe, tuple(v.touchdowns))


@pytest.mark.parametrize("dt", [0.001, 0.005, 2.0 ** -7], ids=["1 kHz", "battery period on a step", "exact times"])
def test_a_batch_flies_its_vehicles_as_they_fly_themselves(dt):
    """GIVEN six vehicles stepped by a FastBatch (with the runtime's protocol: a vehicle Python touched
    is checked, the stale ones and the ones outside step themselves, then may enter) and six twins
    stepping themselves WHEN they take off in offboard, one loses its stream (Hold), one descends
    and touches down, one gets wind (off the fast path), one's fit is read (it stays in the batch)
    and later written from Python (the Python step takes over) and states are read at random steps
    THEN at every read the time, state, reference flown, battery, mode and touchdowns are the twins'
    bit for bit; at the end the fast-step counters agree; the batch reported telemetry due exactly
    when a member's time reached its next_due."""
    if not native_build.available(SOURCE):
        pytest.skip("no C compiler here")
    rnd = random.Random(7)
    cfg = load_vehicle_config(None)
    twins = [[Vehicle(i, cfg, (0.0, 0.0, 0.0), 0.3 * i, engine="c") for i in range(N)] for _ in range(2)]
    batched, alone = twins
    steps, every = round(4.0 / dt), max(1, round(0.01 / dt))     # 4 s, setpoints at 100 Hz or each step
    at = {name: round(s / dt) for name, s in (('arm', 0.03), ('descend', 0.9), ('wind', 1.2), ('lost', 1.5),
                                            ('read', 2.2), ('write', 2.6))}
    batch = FastBatch(batched, BATTERY_PERIOD_S)
    next_due = [0.0] * N
    entered = stale_seen = ground_seen = due_checked = 0
    for k in range(steps):
        touched = []
        for i in range(N):
            for v in (batched[i], alone[i]):
                if k == at['arm'] + i:
                    v.arm(True)
                    v.set_mode(Mode.OFFBOARD)
                descend = i == 3 and k >= at['descend']
                lost = i == 2 and k >= at['lost']
                if (k + i) % every == 0 and not lost:
                    deliver(v, v.t, i, 0.4 if descend else 1.25)
                if i == 4 and k == at['wind']:
                    v.wind = WindState(velocity_m_s=(2.0, 0.0, 0.0))
                if i == 5 and k == at['read']:
                    v.estimator                      # a read: the kernel holds the fit on
                if i == 5 and k == at['write']:
                    v.estimator = v.estimator        # a write: Python holds the state, the slow step takes over
            if (k + i) % every == 0 or (i == 4 and k == at['wind']) or (i == 5 and k in (at['read'], at['write'])):
                touched.append(i)
        for i in touched:
            if batch.inside[i]:
                batch.check(i, next_due[i])
        if k in (at['read'], at['write']):
            assert batch.inside[5] == (k == at['read']), k
        outside = batch.outside
        before = {i: batched[i].t for i in range(N) if batch.inside[i]}
        stale, due = batch.step(dt)
        for i in before:
            if i not in stale:
                due_checked += 1
                assert (i in due) == (batched[i].t >= next_due[i]), (k, i)
                if i in due:
                    next_due[i] = batched[i].t + 0.01
                    batch.set_due(i, next_due[i])
        stale_seen += len(stale)
        for i in list(outside) + list(stale):
            batched[i].step(dt)
        for i in list(outside) + list(stale):
            if batched[i].fast_entry() is not None:
                entered += batch.enter(i, next_due[i])
        for v in alone:
            v.step(dt)
        ground_seen += bool(batched[3].touchdowns) and not alone[3].touchdowns   # never: they agree
        if rnd.random() < 0.02 or k in (at['lost'] - 1, at['lost'], at['lost'] + 1, steps - 1) or \
                at['arm'] <= k < at['arm'] + round(0.3 / dt):     # every step while they take off and enter
            for i in range(N):
                assert state_of(batched[i]) == state_of(alone[i]), (k, i)
    batch.flush()
    for i in range(N):
        assert state_of(batched[i]) == state_of(alone[i]), i
        assert batched[i].counters == alone[i].counters, i
    b = batched
    assert b[0].counters["fast_steps"] > 0.85 * steps and entered >= N and due_checked > 2.5 * steps
    assert stale_seen == 1 and b[2].commander.mode is Mode.HOLD and b[2].commander.failsafe == "offboard"
    assert b[3].touchdowns and b[3].plant_state.landed and ground_seen == 0
    assert not batch.inside[3] and not batch.inside[4] and batch.inside[5] and batch.inside[0]


def test_the_thrust_flown_on_the_fast_path_is_the_last_setpoints():
    """GIVEN a C vehicle on the fast path and a Python-engine twin (which has none), both in offboard
    WHEN setpoints of changing thrust arrive at 100 Hz (taken into the kernel's fit on the fast path)
    THEN after every step the thrust flown (thrust_cmd_n, what ATTITUDE_TARGET's thrust reports) is
    the twin's: the last setpoint's, not the thrust the fast path was entered with."""
    if not native_build.available(SOURCE):
        pytest.skip("no C compiler here")
    cfg = load_vehicle_config(None)
    c, py = (Vehicle(0, cfg, (0.0, 0.0, 0.0), 0.0, engine=e) for e in ("c", "python"))
    taken_in_c = 0
    for k in range(600):
        for v in (c, py):
            if k == 3:
                v.arm(True)
                v.set_mode(Mode.OFFBOARD)
            if k % 10 == 0:
                factor = 1.1 + 0.3 * math.sin(0.05 * k)
                before = v.counters["kernel_setpoints"]
                deliver(v, v.t, 0, factor)
                taken_in_c += v.counters["kernel_setpoints"] - before
            v.step(0.001)
        assert c.thrust_cmd_n == py.thrust_cmd_n, k
    assert c.counters["fast_steps"] > 500 and taken_in_c > 40
