"""fleet/live/agent/ulog_log.py: an agent's CSV and ULog written from the same rows, fed by the
agent's real core and its real row (runner.Agent._log), with a stand-in for the MAVLink link."""
import csv
import math
from types import SimpleNamespace

import numpy as np
import pytest
from pyulog import ULog

from fleet.live.agent.core import AgentCore
from fleet.live.agent.estimate import from_telemetry
from fleet.live.agent.runner import Agent
from fleet.live.agent.setpoint import attitude_target
from fleet.live.agent.ulog_log import AgentLog
from flightlink.wire import VehicleState

G = 9.806
Z = (0.0, 0.0, 0.0)


class FakeAgent(SimpleNamespace):
    """What AgentLog and Agent._log read of an Agent, without sockets or Zenoh."""


def make_agent(tmp_path, vid="uav5"):
    core = AgentCore(vid)
    core.configure_follower("uav4", (1.0, 1.0, 0.2))
    link = SimpleNamespace(sysid=6, mode="OFFBOARD", armed=True, failsafe=False,
                           imu_last=None, imu_prev=None, params={})
    agent = FakeAgent(vid=vid, core=core, link=link, max_thrust_n=25.3, events=[], lockstep=None)
    agent.log = AgentLog(tmp_path, agent)
    return agent


def telemetry(agent, sim_s: float, wall: float, x: float = 0.3):
    """One ODOMETRY + HIGHRES_IMU tick at sim time sim_s, as VehicleLink hands it to the agent."""
    rates_frd = (0.01, -0.02, 0.03)
    est = from_telemetry((1.0 + x, x, -2.0), (0.9998, 0.01, -0.015, 0.005), (0.5, -0.1, 0.05), rates_frd,
                         (0.1, -0.2, -9.9), G, sim_s, wall, wall + 0.0003)
    link = agent.link
    link.imu_prev, link.imu_last = link.imu_last, (sim_s, (0.1, -0.2, -9.9))
    agent.core.own = est
    agent.log.telemetry([est])
    return est


def setpoint(agent, wall: float):
    """The leader's sample arrives; the follower sends a setpoint and logs its row (runner's _log)."""
    core = agent.core
    leader = VehicleState("uav4", 1, wall - 0.004, 0.0, (2.0, 1.5, 2.3), (0.4, 0.0, 0.0), Z, Z, Z, Z, Z, True,
                          "OFFBOARD", "leader")
    core.on_leader_state(leader, wall)
    if core.phase == "idle":
        core.formup(wall)
    cmd = core.command(wall + 0.001)
    Agent._log(agent, wall + 0.001, cmd)
    return cmd


def fly(agent, n: int, sim0: float = 10.0, wall0: float = 1000.0):
    cmds = []
    for j in range(n):
        telemetry(agent, sim0 + 0.01 * j, wall0 + 0.01 * j, x=0.3 + 0.001 * j)
        cmds.append(setpoint(agent, wall0 + 0.01 * j + 0.002))
    return cmds


def read(path):
    u = ULog(str(path))
    return u, {d.name: d.data for d in u.data_list}


def test_the_ulog_is_the_csv_row_for_row(tmp_path):
    """GIVEN a follower that logged 30 setpoints WHEN its uav<I>.ulg is read THEN each row topic has
    30 samples stamped with the rows' sim_s (us), holding the rows' values in NED / FRD to float32,
    and the setpoints are exactly the SET_ATTITUDE_TARGET the agent sent."""
    agent = make_agent(tmp_path)
    cmds = fly(agent, 30)
    agent.log.close()
    rows = list(csv.DictReader(open(tmp_path / "uav5.csv")))
    u, data = read(tmp_path / "uav5.ulg")
    assert len(rows) == 30 and not u.file_corruption

    def col(name):
        return np.array([float(r[name]) for r in rows])
    stamps = [round(float(r["sim_s"]) * 1e6) for r in rows]
    for topic in ("vehicle_local_position", "vehicle_attitude", "vehicle_attitude_setpoint",
                  "vehicle_rates_setpoint", "formation_status"):
        assert list(data[topic]["timestamp"]) == stamps, topic
    lp = data["vehicle_local_position"]
    assert np.array_equal(lp["x"], col("y").astype(np.float32))
    assert np.array_equal(lp["z"], (-col("z")).astype(np.float32))
    assert np.array_equal(lp["vy"], col("vx").astype(np.float32)) and np.isnan(lp["ax"]).all()
    assert list(lp["timestamp_sample"]) == [10_000_000 + 10_000 * j for j in range(30)]   # the ODOMETRY samples
    targets = [attitude_target(c, 25.3) for c in cmds]
    sp, rs = data["vehicle_attitude_setpoint"], data["vehicle_rates_setpoint"]
    assert np.array_equal(sp["q_d[3]"], np.float32([t.q_ned_frd[3] for t in targets]))
    assert np.array_equal(sp["thrust_body[2]"], np.float32([-t.thrust for t in targets]))
    assert np.array_equal(rs["pitch"], np.float32([t.body_rates_frd[1] for t in targets]))
    assert np.array_equal(sp["pitch_body"], (-col("theta_d")).astype(np.float32))
    fs = data["formation_status"]
    assert np.array_equal(fs["error_enu_m[1]"], col("ey").astype(np.float32))
    assert np.array_equal(fs["offset_enu_m[0]"], col("dx").astype(np.float32))
    assert np.array_equal(fs["leader_latency_ms"], col("latency_ms").astype(np.float32))
    assert set(fs["phase"]) == {1} and set(fs["role"]) == {2}               # formup, follower
    assert u.initial_parameters["STT_K3"] == 1.5 and u.msg_info_dict["fleet_vehicle"] == "uav5"


def test_telemetry_topics_status_imu_parameters_and_events(tmp_path):
    """GIVEN telemetry ticks WHEN the vehicle's mode changes, it reports another SIM_THR_MAX_N and the
    agent records an event THEN vehicle_status is written on the change and at 2 Hz otherwise,
    sensor_combined once per IMU sample (its accelerometer, the same tick's gyro), the parameter as a
    change, the event as a logged string."""
    agent = make_agent(tmp_path)
    agent.link.mode = "AUTO.TAKEOFF"
    for j in range(150):                        # 1.5 s at 100 Hz
        if j == 60:
            agent.link.mode = "OFFBOARD"
            agent.link.params["SIM_THR_MAX_N"] = 30.0
            agent.events.append("leader lost: holding")
        est = telemetry(agent, 20.0 + 0.01 * j, 2000.0 + 0.01 * j)
        agent.log.telemetry([est])              # the same sample again (a burst re-read): no second IMU sample
    agent.log.close()
    u, data = read(tmp_path / "uav5.ulg")
    vs = data["vehicle_status"]
    assert [(t - 20_000_000) // 10_000 for t in vs["timestamp"]] == [0, 50, 60, 110]
    assert list(vs["nav_state"]) == [17, 17, 14, 14] and set(vs["system_id"]) == {6}
    sc = data["sensor_combined"]
    assert list(sc["timestamp"]) == [20_000_000 + 10_000 * j for j in range(150)]
    assert set(sc["accelerometer_m_s2[2]"]) == {np.float32(-9.9)} and set(sc["gyro_integral_dt"][1:]) == {10_000}
    assert sc["gyro_rad[1]"][0] == pytest.approx(-0.02) and u.start_timestamp == 20_000_000
    assert u.initial_parameters["SIM_THR_MAX_N"] == pytest.approx(25.3)
    assert [(name, round(v, 3)) for _, name, v in u.changed_parameters] == [("SIM_THR_MAX_N", 30.0)]
    assert [m.message for m in u.logged_messages] == ["uav5: leader lost: holding"]


def test_a_restarted_vehicle_continues_in_a_new_file(tmp_path):
    """GIVEN a vehicle whose clock goes from 10 s back to 0.5 s (it restarted) WHEN the agent logs
    on THEN uav<I>.ulg ends before the restart and uav<I>-1.ulg starts at it; the CSV has every row."""
    agent = make_agent(tmp_path)
    fly(agent, 10, sim0=10.0)
    fly(agent, 10, sim0=0.5, wall0=1100.0)
    agent.log.close()
    first, second = read(tmp_path / "uav5.ulg")[1], read(tmp_path / "uav5-1.ulg")[1]
    assert max(first["formation_status"]["timestamp"]) < 10_100_000
    restarted = second["formation_status"]["timestamp"]
    assert min(restarted) >= 500_000 and len(restarted) == 10
    assert len(list(csv.reader(open(tmp_path / "uav5.csv")))) == 1 + 20


def test_a_ulog_failure_never_reaches_the_flight(tmp_path):
    """GIVEN a ULog that cannot be written (here: its file closed under it) WHEN the agent logs THEN
    nothing is raised to the agent's loop (the hub would hold the vehicle), the CSV goes on, and the
    agent's events say why the ULog stopped."""
    agent = make_agent(tmp_path)
    fly(agent, 3)
    agent.log.ulog.fh.close()
    fly(agent, 3, sim0=10.5)
    assert any(e.startswith("ulog stopped: ValueError") for e in agent.events), agent.events
    agent.log.close()
    assert len(list(csv.reader(open(tmp_path / "uav5.csv")))) == 1 + 6


def test_an_agent_that_never_heard_its_vehicle_leaves_a_valid_empty_log(tmp_path):
    agent = make_agent(tmp_path)
    agent.log.close()
    u, data = read(tmp_path / "uav5.ulg")
    assert data == {} and u.msg_info_dict["sys_name"] == "PX4" and "STT_K1" in u.initial_parameters
    assert math.isclose(u.initial_parameters["SIH_MASS"], 1.0)
