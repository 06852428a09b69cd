"""The agents' C STT law (fleet/live/agent/stt_native.py) against flightcore/laws/stt.py, bit for bit."""
import math
import random

import pytest

from fleet.live.agent.core import AgentCore
from fleet.live.agent.stt_native import SOURCE, NativeStt
from flightcore.dynamics.model import Coefficients
from flightcore.flat import Flat
from flightcore.gains import BacksteppingGains
from flightcore.laws.stt import OwnState, stt_law
from flightcore.vehicle_params import ModelParams
from sitl import native_build

pytestmark = pytest.mark.unit


def _vec(rnd, scale):
    return tuple(rnd.uniform(-scale, scale) for _ in range(3))


def cases(rnd, n):
    """Inputs across the law's branches: the collective guard (the leader dropping away at more than
    g), the tilt limit on roll and pitch (past max_tilt both ways), yaw across +-pi, a leader at rest,
    zero and non-zero offsets with their derivatives."""
    for i in range(n):
        leader = Flat(_vec(rnd, 50.0), _vec(rnd, 5.0), _vec(rnd, 3.0), _vec(rnd, 2.0), _vec(rnd, 1.0))
        if i % 9 == 0:
            leader = Flat(leader.pos)                                   # at rest
        if i % 7 == 0:
            leader = leader._replace(acc=(leader.acc[0], leader.acc[1], -rnd.uniform(9.0, 30.0)))   # guard
        offset = Flat(_vec(rnd, 5.0)) if i % 2 else Flat(_vec(rnd, 5.0), _vec(rnd, 1.0), _vec(rnd, 0.5),
                                                         _vec(rnd, 0.2), _vec(rnd, 0.1))
        chi = [rnd.uniform(-50.0, 50.0) if k % 2 == 0 else rnd.uniform(-5.0, 5.0) for k in range(12)]
        chi[6], chi[8] = rnd.uniform(-1.5, 1.5), rnd.uniform(-1.5, 1.5)      # beyond 80 deg both ways
        chi[10] = rnd.choice((rnd.uniform(-math.pi, math.pi), math.pi - 1e-9, -math.pi + 1e-9))
        yaw = (rnd.uniform(-math.pi, math.pi), rnd.uniform(-1.0, 1.0), rnd.uniform(-2.0, 2.0))
        yield leader, offset, OwnState(tuple(chi), _vec(rnd, 4.0)), yaw


@pytest.mark.parametrize("gains", [BacksteppingGains(), BacksteppingGains(k1=3.0, k2=4.0, k3=0.7, k4=2.5,
                                                                          max_tilt_deg=20.0)],
                         ids=["default gains", "other gains and tilt limit"])
def test_the_c_law_is_the_python_law(gains):
    """GIVEN 20,000 random leader states, offsets, own states and yaw references (see cases) WHEN
    both laws compute the Command THEN every field is identical, and the guard and the tilt limit
    were both exercised."""
    if not native_build.available(SOURCE):
        pytest.skip("no C compiler here")
    c = Coefficients.from_params(ModelParams())
    native = NativeStt(gains, c)
    guarded = tilted = 0
    for leader, offset, own, yaw in cases(random.Random(3), 20000):
        want = stt_law(leader, offset, own, yaw, gains, c)
        assert native(leader, offset, own, yaw) == want, (leader, offset, own, yaw)
        guarded += want.acc_cmd[2] + c.gravity < gains.min_collective_m_s2
        tilted += max(abs(own.chi[6]), abs(own.chi[8])) > math.radians(gains.max_tilt_deg)
    assert guarded > 500 and tilted > 1000, (guarded, tilted)


def test_agents_fly_the_c_law_when_there_is_one():
    """GIVEN an agent core with the stt law WHEN it is made here THEN its "stt" law is the kernel's
    (the leader's too); stt-dob and the others keep their Python laws."""
    if not native_build.available(SOURCE):
        pytest.skip("no C compiler here")
    core = AgentCore("uav0", law="stt")
    assert core.laws["stt"].step.__module__ == "fleet.live.agent.stt_native"
    dob = AgentCore("uav0", law="stt-dob")
    assert dob.laws["stt-dob"].step.__module__ == "flightcore.laws.registry"
