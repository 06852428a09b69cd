"""fleet/sim/mission_leader.py's decisions: when a `fleet sim --mission` flight is over, and when
the leader is too low for its slots (shared with `fleet up --leader external`)."""
import pytest

from fleet.live.external_leader import landing_reason
from fleet.planning.formation import GROUND_MARGIN_M, too_low
from fleet.sim import mission_leader as ml

pytestmark = pytest.mark.unit


def test_a_slot_below_the_leader_nearing_the_ground_is_too_low():
    """GIVEN slots 0.2 m and 0.4 m below the leader THEN it is too low below 0.4 + 0.5 m, not above."""
    offsets = [(1.0, 1.0, 0.2), (-1.0, -1.0, 0.4)]
    assert too_low(0.4 + GROUND_MARGIN_M - 1e-6, offsets)
    assert not too_low(0.4 + GROUND_MARGIN_M + 1e-6, offsets)
    assert not too_low(0.1, [(0.0, 2.0, -1.0)])      # a slot above: only the leader nears the ground (it lands)


def test_the_live_landing_rule_is_the_same_rule():
    class State:
        armed, mode, pos_enu_m = True, "AUTO.LOITER", (0.0, 0.0, 0.85)
    slots = {"uav1": (1.0, 1.0, 0.4)}
    assert landing_reason(State, slots) == "the leader descended to 0.8 m"
    State.pos_enu_m = (0.0, 0.0, 0.95)
    assert landing_reason(State, slots) is None


def test_the_flight_ends_landed_low_or_after_the_hold_past_the_last_item():
    flying = ml.LeaderState(task=None)
    assert ml.ended(flying, 100.0, landed=False, low=False) is None
    assert ml.ended(flying, 1.0, landed=True, low=False) == "the leader landed"
    assert "nears the ground" in ml.ended(flying, 1.0, landed=False, low=True)
    done = flying._replace(done_at_s=10.0)
    assert ml.ended(done, 10.0 + ml.HOLD_AFTER_S - 1e-6, landed=False, low=False) is None
    assert ml.ended(done, 10.0 + ml.HOLD_AFTER_S, landed=False, low=False) == "the last item was reached (2 s hold)"


def test_home_is_on_the_ground_below_the_start():
    assert ml.home_of((3.0, -2.0, 2.4)) == (3.0, -2.0, 0.0)
