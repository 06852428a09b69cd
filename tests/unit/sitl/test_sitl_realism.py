"""The vehicle side of sensors -> estimator (sitl/vehicle/onboard_estimator.py), the rotor lag, the fault failsafe; pure, no sockets."""
from __future__ import annotations

import math
import time

import pytest

from flightcore.errors import ConfigError
from flightlink.px4modes import Mode
from sitl.native.step import NativeTick
from sitl.vehicle import commander as cm
from sitl.vehicle.config import load_vehicle_config, parameter_table
from sitl.vehicle.onboard_estimator import Onboard
from sitl.vehicle.vehicle import Vehicle

pytestmark = [pytest.mark.unit, pytest.mark.native]
DT = 0.001


def hover(cfg, seconds: float, vehicle=None) -> Vehicle:
    v = vehicle or Vehicle(0, cfg, (0.0, 0.0, 0.0), 0.0, "auto")
    if vehicle is None:
        assert v.arm(True) == cm.ACCEPTED and v.takeoff(2.0) == cm.ACCEPTED
    for _ in range(round(seconds / DT)):
        v.step(DT)
    return v


def test_ideal_sensors_keep_the_c_tick_and_the_truth():
    v = Vehicle(0, load_vehicle_config(None), engine="auto")
    assert v.onboard is None and v.chi is v.plant_state.chi
    assert isinstance(v.tick, NativeTick) or v.engine == "python"
    assert "SYS_FAILURE_EN" in {name for name, _, _ in parameter_table(v.config)}
    assert not {"SIH_T_TAU", "SIM_GYR_NOISE"} & {name for name, _, _ in parameter_table(v.config)}


def test_a_hovering_vehicle_flies_on_its_estimate_and_the_same_seed_repeats():
    cfg = load_vehicle_config(None, "px4-sih", 0.05)
    assert cfg.realism == "sensors px4-sih, motor lag 0.05 s" and cfg.mixer.enabled
    a, b = hover(cfg, 6.0), hover(cfg, 6.0)
    assert a.chi == b.chi and a.true_chi == b.true_chi                   # seeded: a run repeats
    err = math.dist(a.pos, (a.true_chi[0], a.true_chi[2], a.true_chi[4]))
    assert 1e-3 < err < 0.3 and abs(a.true_chi[4] - 2.0) < 0.3, (err, a.true_chi)
    assert a.commander.mode is Mode.HOLD and a.estimator_ok


@pytest.mark.parametrize("failure, reason", [("wrong", "gnss position innovation test failed"),
                                             ("garbage", "non-finite GNSS reading")])
def test_a_gnss_failure_is_an_ekf_fault_then_a_descend_and_a_landing(failure, reason):
    v = hover(load_vehicle_config(None, "px4-sih"), 5.0)
    assert v.inject_gnss_failure(failure)
    hover(None, 2.0, v)
    assert not v.estimator_ok and reason in v.onboard.fault
    texts = [t for _, t in v.texts]
    assert any(t.startswith("EKF fault: ") for t in texts) and any("switching to Descend" in t for t in texts)
    assert v.commander.mode is Mode.LAND and v.commander.failsafe == "estimator"
    assert v.set_mode(Mode.HOLD) == cm.TEMPORARILY_REJECTED
    assert all(math.isfinite(x) for x in v.chi)
    hover(None, 8.0, v)
    assert not v.commander.armed and v.plant_state.landed and all(math.isfinite(x) for x in v.chi)


def test_sensors_and_estimator_cost_per_step_is_bounded():
    cfg = load_vehicle_config(None, "px4-sih")
    v = Vehicle(0, cfg)
    ob = Onboard(cfg.sensors, 0, v.plant_state.chi, v.c, cfg.ekf.height_ref)
    chi, acc = (0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3, 0.0), (0.0, 0.0, 0.0)
    n = 2000
    t0 = time.perf_counter()
    for k in range(1, n + 1):
        ob.step(chi, acc, k * DT, DT)
        ob.seen(k * DT)
    us = (time.perf_counter() - t0) / n * 1e6
    print(f"sensors + estimator (250 Hz) + propagation: {us:.1f} us per 1 kHz step")
    assert us < 1000.0 and ob.healthy


def test_ekf2_hgt_ref_set_in_flight_reaches_the_running_estimator():
    """GIVEN a px4-sih vehicle (EKF2_HGT_REF 1, PX4's default: GNSS height fused) WHEN PARAM_SET makes it
    0 THEN the running estimator fuses the baro alone from its next step; out of range is refused."""
    v = Vehicle(0, load_vehicle_config(None, "px4-sih"))
    assert v.onboard.est_params.height_ref == 1
    v.configure(v.config.with_param("EKF2_HGT_REF", 0))
    assert v.onboard.est_params.height_ref == 0
    with pytest.raises(ConfigError, match="EKF2_HGT_REF"):
        v.config.with_param("EKF2_HGT_REF", 2)
