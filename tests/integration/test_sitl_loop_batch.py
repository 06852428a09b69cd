"""The sitl real-time loop's step with the fast-path batch and its C setpoint reader
(sitl/native/batch.py, sitl/native/link_reader.py) against the same loop with every vehicle stepping and
reading itself, over real loopback UDP: what the agents and the ground station receive and the
vehicles' states."""
import pytest
from pymavlink.dialects.v20 import common as mavlink

from fleet.live.agent.mavlink_io import UNUSED_STREAMS
from flightlink.native import build as native_build
from flightlink.px4_streams import MODE_RATES
from flightlink.px4modes import Mode
from sitl.native.step import SOURCE
from sitl_loop_helpers import THIRD_MODE, Fleet, N, observed

pytestmark = pytest.mark.native
STEPS = 3000


@pytest.mark.parametrize("rate_hz", [1000.0, 75.0], ids=["1 kHz", "75 Hz: each 100 Hz tick late"])
def test_the_batched_loop_flies_and_streams_as_the_unbatched_loop(ports, rate_hz):
    """GIVEN three vehicles in a batched loop and three twins in the same loop without the batch,
    each with an agent that claims its API link WHEN they arm, take offboard setpoints at 100 Hz
    between telemetry ticks, one gets HIGHRES_IMU set to 50 Hz, one a parameter burst and a refused
    setpoint, one is sent to Hold over MAVLink, one loses its setpoints (Hold) THEN every agent
    receives the same messages on the same steps with the same sequence numbers and payloads, and
    the vehicles' states, schedulers, seq and tx counters agree whenever read; the batch stepped
    and the C reader read most of it."""
    if not native_build.available(SOURCE):
        pytest.skip("no C compiler here")
    fleets = [Fleet(ports.instance(0), ports.gcs_port, True, rate_hz),
              Fleet(ports.instance(N), ports.gcs_port + 1, False, rate_hz)]
    try:
        for step in range(STEPS):
            for f in fleets:
                for k, u in enumerate(f.units):
                    v = u.vehicle
                    if step == 1:                    # what an agent asks for (fleet/live/agent/mavlink_io.py)
                        for msg_id in (mavlink.MAVLINK_MSG_ID_ODOMETRY, mavlink.MAVLINK_MSG_ID_HIGHRES_IMU):
                            f.send(k, f.command(k, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 10000.0))
                        for msg_id in UNUSED_STREAMS:
                            f.send(k, f.command(k, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, -1.0))
                    if step == 25:                   # after its first setpoints
                        v.arm(True, force=True)
                        v.set_mode(Mode.OFFBOARD)
                    if (step + 3 + k) % 10 == 0 and not (k == 2 and step > 1537):   # between telemetry ticks
                        f.send(k, f.setpoint(k))
                    if k == 1 and step == 1200:
                        f.send(k, f.command(k, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                                            mavlink.MAVLINK_MSG_ID_HIGHRES_IMU, 20000.0))
                    if k == 0 and step == 1703:            # refused (thrust over 1): a STATUSTEXT goes out
                        f.send(k, f.setpoint(k, thrust_factor=10.0))
                    if k == 1 and step == 2203:            # to Hold over MAVLink: off the fast path
                        f.send(k, f.command(k, mavlink.MAV_CMD_DO_SET_MODE, 1.0, 4.0, 3.0))
                    if k == 2 and step in (800, 1000):      # sends that fail (EACCES), then the agent again
                        remote = ("255.255.255.255", 14540) if step == 800 else f.agents[k][0].getsockname()
                        f.retarget(k, remote)
                    if k == 0 and step in (1800, 2000):     # HIGHRES_IMU off, then on again at 100 Hz
                        f.send(k, f.command(k, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                                            mavlink.MAVLINK_MSG_ID_HIGHRES_IMU, -1.0 if step == 1800 else 10000.0))
                    if k == 0 and step == 2407:            # on the GCS link, on a step a setpoint comes too
                        f.to_gcs_link(k, f.station_mav.param_request_read_encode(v.sysid, 1, b"MPC_XY_VEL_MAX", -1))
                    if k == 1 and step == 900:             # a ground station's rate: ATTITUDE 30 Hz, GPOS 5
                        f.to_gcs_link(k, f.station_mav.command_long_encode(
                            v.sysid, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, mavlink.MAVLINK_MSG_ID_ATTITUDE,
                            1e6 / 30, 0, 0, 0, 0, 0))
                    if k == 0 and step in (1300, 1600):    # GPOS off on the GCS link, then the mode's rate again
                        f.to_gcs_link(k, f.station_mav.command_long_encode(
                            v.sysid, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, -1.0 if step == 1300 else 0.0, 0, 0, 0, 0, 0))
                    if k == 0 and step == 1500:
                        _, mav, _ = f.agents[k]
                        f.send(k, mav.param_request_list_encode(v.sysid, 1).pack(mav))
                f.step()
            if step % 97 == 0 or step in (1201, 1501, 1704, 2204, 2407, STEPS - 1):
                fleets[0].loop.batch.flush()         # what the batch sent, into the endpoints (as a status read)
                for a, b in zip(*(f.units for f in fleets)):
                    assert observed(a) == observed(b), step
        for k in range(N):
            assert fleets[0].received[k] == fleets[1].received[k], k
            assert fleets[0].heard[k] == fleets[1].heard[k], k
        fleets[0].loop.batch.flush()
        for a, b in zip(*(f.units for f in fleets)):
            assert a.vehicle.counters == b.vehicle.counters and a.mavlink.api.counters["tx_messages"] == \
                b.mavlink.api.counters["tx_messages"]
        batched = fleets[0].units
        assert batched[0].vehicle.counters["fast_steps"] > 0.8 * STEPS
        assert batched[1].vehicle.commander.mode is Mode.HOLD
        # the lost stream's failsafe: Hold, and 40 s of vehicle time at 75 Hz reach its Land
        assert batched[2].vehicle.commander.mode is (Mode.HOLD if rate_hz == 1000.0 else Mode.LAND)
        assert any(t == "STATUSTEXT" for _, t, _, _ in fleets[0].received[0])
        assert any(t == "PARAM_VALUE" for _, t, _, _ in fleets[0].received[0])
        odometry = sum(t == "ODOMETRY" for _, t, _, _ in fleets[0].received[0])
        assert odometry > 0.09 * STEPS
        taken = batched[0].mavlink.api.counters["rx_setpoint_datagrams_in_c"]
        assert taken > 0.8 * STEPS / 10, taken                      # most setpoints read in C
        reads = fleets[0].loop.batch.reads
        print("API links read by the batch", reads)
        assert reads > 0.7 * N * STEPS / 10, reads                 # most of them by the batch's reads
        # only for Hold (k = 1) and the lost stream (k = 2): the setpoints C took keep the others fresh
        assert fleets[0].loop.batch.leaves == 2, fleets[0].loop.batch.leaves
        sent = [u.mavlink.api.counters["tx_telemetry_datagrams_in_c"] for u in batched]
        print("telemetry datagrams sent from the batch step", sent, "of", odometry, "ODOMETRY")
        assert sent[0] > 0.7 * odometry, sent                       # most telemetry sent from the step
        heard = fleets[0].heard
        attitude = [sum(t == "ATTITUDE" for _, t, _, _ in heard[k]) for k in range(N)]
        gcs_sent = [u.mavlink.gcs.counters["tx_telemetry_datagrams_in_c"] for u in batched]
        print("GCS datagrams sent from the batch step", gcs_sent, "of", attitude, "with ATTITUDE")
        assert gcs_sent[0] > 0.7 * attitude[0] and gcs_sent[1] > 0.5 * attitude[1], (gcs_sent, attitude)
        third_hz = MODE_RATES[THIRD_MODE]["ATTITUDE"]       # the third link's C-framed stream (payload, MINIMAL)
        third_ticks = int(batched[0].vehicle.t * third_hz)
        third_sent = [u.mavlink.payload.counters["tx_telemetry_datagrams_in_c"] for u in batched]
        print("payload-link datagrams sent from the batch step", third_sent, "of", third_ticks, "ATTITUDE ticks")
        # (MINIMAL's 1 Hz VFR_HUD and 0.5 Hz GPS_RAW_INT are Python's, on ATTITUDE's ticks: those go from Python)
        assert third_sent[0] > 0.6 * third_ticks, (third_sent, third_ticks)
        assert any(t == "PARAM_VALUE" for _, t, _, _ in heard[0])
        for k, name in ((0, "ATTITUDE_TARGET"), (0, "VFR_HUD"), (1, "GLOBAL_POSITION_INT"), (2, "LOCAL_POSITION_NED")):
            assert any(t == name for _, t, _, _ in heard[k]), (k, name)
        ticks = 200 * min(1.0, 100.0 / rate_hz)      # 100 Hz telemetry ticks in the 200 steps of a refused remote
        errors = batched[2].mavlink.api.counters["tx_errors"]
        assert 2 * 0.9 * ticks <= errors <= 2 * ticks + 10, errors   # two frames a tick, a few other messages
    finally:
        for f in fleets:
            f.close()


def test_a_fenced_vehicle_is_checked_in_a_batched_loop_as_in_an_unbatched_one(ports):
    """GIVEN GF_MAX_VER_DIST 1 m (GF_ACTION at PX4's default, Hold) on three vehicles in a batched
    loop and on their twins in a loop without the batch WHEN they climb offboard (attitude setpoints
    at 100 Hz, 1.2x hover thrust) past 1 m THEN every vehicle is held, at the same step in both
    loops, below 1.3 m: the fence is checked at 50 Hz whether or not the C batch could fly it."""
    import dataclasses
    if not native_build.available(SOURCE):
        pytest.skip("no C compiler here")
    from sitl.vehicle.config import load_vehicle_config
    cfg = load_vehicle_config(None)
    cfg = dataclasses.replace(cfg, commander=dataclasses.replace(cfg.commander, geofence_max_ver_dist_m=1.0))
    fleets = [Fleet(ports.instance(0), ports.gcs_port, True, cfg=cfg),
              Fleet(ports.instance(N), ports.gcs_port + 1, False, cfg=cfg)]
    held_at, flew = [[None] * N for _ in fleets], [[False] * N for _ in fleets]
    try:
        for step in range(3000):
            for j, f in enumerate(fleets):
                for k, u in enumerate(f.units):
                    v = u.vehicle
                    if step == 25:
                        v.arm(True, force=True)
                        v.set_mode(Mode.OFFBOARD)
                    if (step + 3 + k) % 10 == 0:
                        f.send(k, f.setpoint(k))
                    if v.commander.mode is Mode.OFFBOARD:
                        flew[j][k] = True
                    if held_at[j][k] is None and flew[j][k] and v.commander.mode is Mode.HOLD:
                        held_at[j][k] = (step, v.pos[2])           # out of Offboard: the breach's Hold
                f.step()
        assert held_at[0] == held_at[1], held_at
        for step, z in held_at[0]:
            assert 1.0 <= z < 1.3, held_at
    finally:
        for f in fleets:
            f.close()
