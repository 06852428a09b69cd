"""PX4's own Zenoh interface of a vehicle (sitl/zenoh/px4_plane.py), seen as a ROS 2 node on
rmw_zenoh sees it: a real router and sessions on loopback (this test's port, scouting off), keys
from rosbags' type hashes, payloads decoded and encoded by rosbags, attachments read by zenoh-ext,
tokens listed by a liveliness query (tests/integration/px4_zenoh_helpers.py). Values are compared
with the same vehicle's MAVLink telemetry of the same instant (same time_boot_ms); waits are on the
vehicle's own clock or generous wall bounds (tests/waiting.py)."""
import math
import time

import numpy as np
import pytest

from flightlink.zsession import open_client, open_router
from mavclient import MavClient
from px4_zenoh_helpers import Listener, key, tokens
from waiting import wait_for

STREAMED = ("vehicle_odometry", "vehicle_attitude", "vehicle_local_position", "vehicle_global_position",
            "sensor_combined", "vehicle_status", "vehicle_control_mode", "failsafe_flags", "vehicle_land_detected",
            "battery_status", "home_position", "vehicle_gps_position", "estimator_status_flags",
            "position_setpoint_triplet")
# once per vehicle_command / TIMESYNC answer / stick input
OUT = STREAMED + ("vehicle_command_ack", "timesync_status", "manual_control_setpoint")
SLOW = {"vehicle_status": 2, "vehicle_control_mode": 2, "failsafe_flags": 2, "vehicle_land_detected": 1,
        "battery_status": 1, "home_position": 0.5, "vehicle_gps_position": 10, "estimator_status_flags": 1,
        "position_setpoint_triplet": 1}                                  # Hz; the others at the 100 Hz frame
IN = ("offboard_control_mode", "trajectory_setpoint", "vehicle_attitude_setpoint", "vehicle_rates_setpoint",
      "vehicle_command", "manual_control_input")


@pytest.fixture
def router(ports):
    r = open_router(ports.router)
    yield ports.router
    r.close()


@pytest.fixture
def session(router):
    s = open_client(router)
    yield s
    s.close()


def f32(x) -> float:
    return float(np.float32(x))


def euler_from_q(q) -> tuple:
    """roll, pitch, yaw (ZYX) of a w,x,y,z quaternion: what MAVLink ATTITUDE carries for it."""
    w, x, y, z = (float(c) for c in q)
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def test_a_vehicle_publishes_px4_topics_that_rosbags_decodes_and_mavlink_agrees_with(
        spawn, session, router, ports, px4_typestore):
    """GIVEN a vehicle (instance I >= 1, so namespace px4_I) on ROS domain 3, with its PX4 Zenoh interface on
    THEN its node, one MP token per /fmu/out topic (best-effort, volatile, depth 1) and one MS token per
    /fmu/in topic are listed, under the keys rosbags' hashes give
    WHEN a ROS-2-like subscriber listens while it takes off over MAVLink
    THEN every sample decodes with rosbags, carries a 33-byte attachment (seq rising by 1 a sample, a Unix ns
    stamp, one GID per publisher), and vehicle_local_position / vehicle_odometry / vehicle_attitude equal
    the same instant's LOCAL_POSITION_NED and ATTITUDE to float32 precision; vehicle_status says armed"""
    inst, store, domain = ports.instance(0), px4_typestore, 3
    assert inst >= 1
    spawn("sitl", *ports.sitl_args(0), "--zenoh", router, "--ros-domain", str(domain))
    c = MavClient.calling(14580 + inst, inst + 1)
    listener = None
    try:
        c.connect(30)
        toks = wait_for("the vehicle's 24 liveliness tokens",
                        lambda: (t := [k for k in tokens(session, domain) if f"/%px4_{inst}/" in k]) and len(t) == 24
                        and t, 60)
        nodes = [t for t in toks if t.split("/")[5] == "NN"]
        assert len(nodes) == 1 and nodes[0].split("/")[6:8] == ["%", f"%px4_{inst}"], nodes
        for kind, names in (("MP", OUT), ("MS", IN)):
            for topic in names:
                direction = "out" if kind == "MP" else "in"
                data_key = key(store, domain, inst, direction, topic)
                ros_topic, ros_type, ros_hash = data_key.split("/", 1)[1].rsplit("/", 2)
                found = [t for t in toks if t.split("/")[5] == kind and t.split("/")[9] == "%" + ros_topic.replace("/", "%")]
                assert len(found) == 1, (topic, toks)
                parts = found[0].split("/")
                assert parts[10:12] == [ros_type, ros_hash]
                want = {"vehicle_command": "2:2:,10:,:,:,,", "vehicle_command_ack": ":2:,10:,:,:,,"}
                assert parts[12] == want.get(topic, "2:2:,1:,:,:,,"), (topic, parts[12])
        listener = Listener(session, store, domain, inst, STREAMED + ("manual_control_setpoint",))
        assert c.arm() == 0 and c.takeoff() == 0
        c.wait_text("Takeoff complete", 60)
        c.pump_vehicle(1.0)
        wait_for("a second of every topic", lambda: all(len(listener.all(t)) >= (1 if t in SLOW else 50)
                                                        for t in STREAMED), 60)
        c.pump_vehicle(1.0)
        lpos = {m.timestamp // 1000: m for m, _, _ in listener.all("vehicle_local_position")}
        odom = {m.timestamp // 1000: m for m, _, _ in listener.all("vehicle_odometry")}
        att = {m.timestamp // 1000: m for m, _, _ in listener.all("vehicle_attitude")}
        pairs = [(m, lpos[m.time_boot_ms], odom[m.time_boot_ms]) for _, m in c.log
                 if m.get_type() == "LOCAL_POSITION_NED" and m.time_boot_ms in lpos and m.time_boot_ms in odom]
        assert len(pairs) >= 5, f"{len(pairs)} instants in common"
        moving = 0
        for m, lp, od in pairs:
            mav = (m.x, m.y, m.z, m.vx, m.vy, m.vz)
            assert (f32(lp.x), f32(lp.y), f32(lp.z), f32(lp.vx), f32(lp.vy), f32(lp.vz)) == tuple(map(f32, mav))
            assert tuple(map(f32, od.position)) + tuple(map(f32, od.velocity)) == tuple(map(f32, mav))
            moving += abs(m.vz) > 0.05
        assert moving >= 1, "no pair while climbing"
        att_pairs = [(m, att[m.time_boot_ms]) for _, m in c.log
                     if m.get_type() == "ATTITUDE" and m.time_boot_ms in att]
        assert len(att_pairs) >= 20
        for m, a in att_pairs:
            for got, want in zip(euler_from_q(a.q), (m.roll, m.pitch, m.yaw)):
                assert abs(math.remainder(got - want, 2 * math.pi)) < 2e-6, (got, want)
        status = listener.last("vehicle_status")
        assert status.arming_state == 2 and status.nav_state == 4 and status.system_id == inst + 1
        gpos = {m.timestamp // 1000: m for m, _, _ in listener.all("vehicle_global_position")}
        gpairs = [(m, gpos[m.time_boot_ms]) for _, m in c.log
                  if m.get_type() == "GLOBAL_POSITION_INT" and m.time_boot_ms in gpos]
        assert gpairs
        for m, g in gpairs:        # MAVLink's 1e-7 degrees and mm are PX4's rounding of the same numbers
            assert abs(g.lat * 1e7 - m.lat) <= 1 and abs(g.lon * 1e7 - m.lon) <= 1 and abs(g.alt * 1000 - m.alt) <= 1
        assert not listener.last("vehicle_land_detected").landed
        mode = listener.last("vehicle_control_mode")
        assert mode.flag_armed and mode.flag_control_auto_enabled and not mode.flag_control_offboard_enabled
        assert not listener.last("failsafe_flags").offboard_control_signal_lost
        bat = listener.last("battery_status")
        assert bat.connected and bat.cell_count == 4 and 14.0 < bat.voltage_v < 16.9 and 0 < bat.remaining <= 1
        assert abs(sum(bat.voltage_cell_v) - bat.voltage_v) < 1e-3
        home, mhome = listener.last("home_position"), c.last.get("HOME_POSITION")
        assert home.valid_hpos and (home.x, home.y, home.z) == (0.0, 0.0, 0.0)
        if mhome is not None:
            assert abs(home.lat * 1e7 - mhome.latitude) <= 1 and abs(home.alt * 1000 - mhome.altitude) <= 1
        imu = listener.all("sensor_combined")[-1][0]
        assert abs(math.dist(imu.accelerometer_m_s2, (0, 0, 0)) - 9.81) < 0.5      # hovering: 1 g of specific force
        # attachments: 33 bytes, seq + 1 per sample of a publisher, ns since the epoch, one GID per publisher
        gids = set()
        for t in STREAMED:
            samples = listener.all(t)
            assert all(n == 33 for _, _, n in samples)
            seqs = [a[0] for _, a, _ in samples]
            # best-effort with DROP congestion control may lose one on a loaded host: never reorder, rarely lose
            assert all(b > a for a, b in zip(seqs, seqs[1:])), t
            lost = seqs[-1] - seqs[0] + 1 - len(seqs)
            assert lost <= max(2, 0.1 * len(seqs)), (t, lost, len(seqs))
            assert abs(samples[-1][1][1] / 1e9 - time.time()) < 3600
            assert len({a[2] for _, a, _ in samples}) == 1
            gids.add(samples[0][1][2])
        assert len(gids) == len(STREAMED) and all(len(g) == 16 for g in gids)
        rates = {t: (len(listener.all(t)) - 1) / ((listener.all(t)[-1][0].timestamp - listener.all(t)[0][0].timestamp) / 1e6)
                 for t in ("vehicle_odometry", "vehicle_attitude")}
        assert all(95 <= hz <= 101 for hz in rates.values()), rates      # per simulated second
        # the navigator's triplet: holding after the takeoff (LOITER where it holds, AMSL); the receiver's fix
        tri = listener.last("position_setpoint_triplet").current
        lp = listener.last("vehicle_local_position")
        assert tri.valid and tri.type == 2 and not listener.last("position_setpoint_triplet").next.valid
        assert abs(tri.alt - (home.alt - lp.z)) < 0.5 and abs(tri.lat - home.lat) < 1e-5
        gps = listener.last("vehicle_gps_position")
        assert gps.fix_type == 3 and gps.device_id == 0xAF0004 and abs(gps.altitude_msl_m - (home.alt - lp.z)) < 0.5
        flags = listener.last("estimator_status_flags")
        assert flags.cs_in_air and flags.cs_gnss_pos and flags.cs_baro_hgt and not flags.cs_vehicle_at_rest
        # sticks from a ROS 2 node (/fmu/in/manual_control_input, a MAVLink source): taken and published back
        from px4_zenoh_helpers import cdr
        stick_key = key(store, domain, inst, "in", "manual_control_input")
        stick = cdr(store, "ManualControlSetpoint", valid=True, data_source=3, pitch=0.25, roll=0.0, yaw=0.0,
                    throttle=0.0)

        def taken():
            session.put(stick_key, stick)
            return [m for m, _, _ in listener.all("manual_control_setpoint") if m.data_source == 3]
        got = wait_for("manual_control_setpoint of the stick input", taken, 30, poll_s=0.05)
        assert got[-1].valid and got[-1].pitch == 0.25 and got[-1].throttle == 0.0
    finally:
        if listener is not None:
            listener.close()
        c.close()


def test_px4_zenoh_off_declares_nothing_and_a_bad_domain_is_one_line(spawn, session, router, ports, cli_env):
    """GIVEN --px4-zenoh off THEN the vehicle is on Zenoh (its fleet token) but declares no rmw_zenoh token;
    --ros-domain 300 is refused in one line naming the flag."""
    import subprocess
    r = subprocess.run(["sitl", *ports.sitl_args(1), "--zenoh", "none", "--ros-domain", "300"], capture_output=True,
                       text=True, env=cli_env, timeout=60)
    assert r.returncode != 0 and "--ros-domain: must be 0..232" in r.stderr and "Traceback" not in r.stderr
    spawn("sitl", *ports.sitl_args(0), "--zenoh", router, "--px4-zenoh", "off")
    alive = []
    session.liveliness().declare_subscriber("fleet/alive/**", lambda s: alive.append(str(s.key_expr)), history=True)
    wait_for("the vehicle's fleet token", lambda: alive, 60)
    assert tokens(session, 0) == []


def test_a_ros2_style_offboard_flight_with_rosbags_cdr_only(spawn, session, router, ports, px4_typestore):
    """GIVEN a vehicle and nothing but rosbags-serialized px4_msgs on its /fmu/in keys (as px4_ros_com's
    offboard_control publishes them), its state read from /fmu/out
    WHEN malformed payloads, a wrong type hash and a wrong size arrive
    THEN they are dropped and counted (sim/status), the vehicle unmoved
    WHEN vehicle_command arms it and takes off, then offboard_control_mode (position) + trajectory_setpoint
         stream at 10 Hz and DO_SET_MODE switches to Offboard
    THEN it flies to the setpoint (NED 2, -1, -4)
    WHEN the proof of life (offboard_control_mode) stops while setpoints still come
    THEN after COM_OF_LOSS_T it fails over to Hold (PX4's offboard loss); setpoints without it are counted
         and not flown
    WHEN vehicle_command lands it
    THEN it lands and disarms"""
    import json

    from flightlink import keys
    from px4_zenoh_helpers import cdr
    inst, store, sysid = ports.instance(0), px4_typestore, ports.instance(0) + 1
    spawn("sitl", *ports.sitl_args(0), "--zenoh", router)
    listener = Listener(session, store, 0, inst, ("vehicle_status", "vehicle_local_position", "vehicle_command_ack"))
    status = []
    session.declare_subscriber(keys.sim_status(ports.vid(0)), lambda s: status.append(json.loads(s.payload.to_bytes())))
    in_key = {t: key(store, 0, inst, "in", t) for t in IN}

    def st():
        return listener.last("vehicle_status")

    def pos():
        lp = listener.last("vehicle_local_position")
        return (lp.x, lp.y, lp.z) if lp is not None else None

    def command(cmd: int, *params):
        p = list(params) + [0.0] * (7 - len(params))        # px4_ros_com leaves the others 0
        session.put(in_key["vehicle_command"], cdr(store, "VehicleCommand", timestamp=st().timestamp,
                                                   param1=p[0], param2=p[1], param3=p[2], param4=p[3], param5=p[4],
                                                   param6=p[5], param7=p[6], command=cmd, target_system=sysid,
                                                   target_component=1, source_system=1, source_component=1,
                                                   from_external=True))

    def offboard(target, ocm=True):
        t = st().timestamp
        if ocm:
            session.put(in_key["offboard_control_mode"], cdr(store, "OffboardControlMode", timestamp=t, position=True))
        session.put(in_key["trajectory_setpoint"], cdr(store, "TrajectorySetpoint", timestamp=t, position=list(target),
                                                       velocity=[math.nan] * 3, acceleration=[math.nan] * 3,
                                                       jerk=[math.nan] * 3, yaw=math.nan, yawspeed=math.nan))

    def stream(target, until, what, ocm=True, timeout=60.0):
        end = time.monotonic() + timeout
        while not until():
            assert time.monotonic() < end, f"timed out streaming to {target} for {what}; status {st()}, at {pos()}"
            offboard(target, ocm)
            time.sleep(0.1)
    try:
        wait_for("vehicle_status and a position", lambda: st() is not None and pos() is not None, 60)
        p0 = pos()
        # malformed: bad size, big-endian CDR, a right payload on a wrong type hash, a wrong-size command
        good = cdr(store, "TrajectorySetpoint", position=[0.0, 0.0, -50.0])
        session.put(in_key["trajectory_setpoint"], good[:-3])
        session.put(in_key["trajectory_setpoint"], b"\x00\x00\x00\x00" + good[4:])
        session.put(key(store, 0, inst, "in", "trajectory_setpoint", "RIHS01_" + "0" * 64), good)
        session.put(in_key["vehicle_command"], cdr(store, "VehicleCommand", command=400, param1=1.0)[:40])
        wait_for("the four counted in sim/status", lambda: status and status[-1]["counters"]["px4_in_bad_payload"] == 3
                 and status[-1]["counters"]["px4_in_wrong_hash"] == 1, 60)
        assert st().arming_state == 1 and math.dist(pos(), p0) < 0.01
        # arm and take off with vehicle_command
        command(400, 1.0)
        wait_for("armed", lambda: st().arming_state == 2, 30)
        ack = wait_for("the arm command's ack", lambda: listener.last("vehicle_command_ack"), 30)
        assert (ack.command, ack.result, ack.target_system, ack.target_component) == (400, 0, 1, 1)
        command(22, *[math.nan] * 7)                          # param7 NaN: MIS_TAKEOFF_ALT
        wait_for("takeoff done (Hold at 2.5 m)", lambda: st().nav_state == 4 and abs(pos()[2] + 2.5) < 0.2, 60)
        # offboard, as px4_ros_com: setpoints first, then the mode switch
        target = (2.0, -1.0, -4.0)
        stream(target, lambda: st().nav_state == 14 or (command(176, 1.0, 6.0) and False), "Offboard")
        stream(target, lambda: math.dist(pos(), target) < 0.3, "the setpoint reached")
        assert st().nav_state == 14 and not st().failsafe
        # the proof of life stops, the setpoints do not: PX4 fails over after COM_OF_LOSS_T
        t_stop = st().timestamp
        stream(target, lambda: st().nav_state == 4, "the offboard loss failsafe", ocm=False)
        assert st().failsafe and st().timestamp - t_stop >= 0.9e6
        n0 = status[-1]["counters"]["px4_in_without_ocm"]
        for _ in range(10):                                   # setpoints alone do not bring Offboard back
            offboard(target, ocm=False)
            time.sleep(0.1)
        wait_for("unflown setpoints counted", lambda: status[-1]["counters"]["px4_in_without_ocm"] >= n0 + 10, 30)
        assert st().nav_state == 4
        command(21)
        wait_for("landed and disarmed", lambda: st().arming_state == 1, 90)
        assert abs(pos()[2]) < 0.1 and math.dist(pos()[:2], target[:2]) < 0.5
        assert status[-1]["counters"]["px4_commands"] >= 4
    finally:
        listener.close()


def test_in_lockstep_the_px4_topics_carry_the_simulation_clock(spawn, ports, px4_typestore):
    """GIVEN `sitl --lockstep` paced by `fleet clock --speed 2` (its router), a subscriber on vehicle_odometry
    THEN the messages' timestamps are the vehicle's sim time (µs since boot, as PX4's hrt), and the
    attachments' source time is the clock's epoch + that sim time: (stamp_ns - timestamp * 1000) stays
    the same while sim time runs twice as fast as the wall clock, and 100 samples per simulated second."""
    spawn("fleet", "clock", "--router", ports.router, "--speed", "2", "--quiet", name="clock")
    spawn("sitl", *ports.sitl_args(0), "--lockstep", "--zenoh", ports.router)
    session = wait_for("a session to the clock's router", lambda: _try_open(ports.router), 60)
    listener = Listener(session, px4_typestore, 0, ports.instance(0), ("vehicle_odometry",))
    try:
        # from the first frame on the clock: the sample of t = 0 may leave before the first grant, whose
        # epoch the vehicle's source time then does not have yet (on a loaded host it is all there is)
        wait_for("odometry after t = 0", lambda: [m for m, _, _ in listener.all("vehicle_odometry") if m.timestamp > 0], 60)
        w0, first = time.monotonic(), listener.all("vehicle_odometry")[-1]
        time.sleep(3.0)
        w1, last = time.monotonic(), listener.all("vehicle_odometry")[-1]
        sim_s = (last[0].timestamp - first[0].timestamp) / 1e6
        epochs = [a[1] - m.timestamp * 1000 for m, a, _ in (first, last)]
        print(f"lockstep px4 odometry: {sim_s:.2f} s sim in {w1 - w0:.2f} s wall, epochs {epochs}")
        assert abs(epochs[0] - epochs[1]) <= 1_000_000, epochs          # within 1 ms: Unix = epoch + sim time
        assert sim_s > 1.3 * (w1 - w0 - 0.5), (sim_s, w1 - w0)         # the clock's speed 2, not the wall's
        samples = [m.timestamp for m, _, _ in listener.all("vehicle_odometry")
                   if first[0].timestamp <= m.timestamp <= last[0].timestamp]
        assert all(t % 10_000 == 0 for t in samples), samples[:5]      # on the 100 Hz frame's instants
        assert len(samples) >= 0.9 * (sim_s * 100 + 1)
    finally:
        listener.close()
        session.close()


def _try_open(endpoint):
    try:
        return open_client(endpoint)
    except Exception:
        return None


def test_two_vehicles_of_one_process_are_two_nodes_in_their_px4_namespaces(spawn, session, router, ports):
    """GIVEN `sitl --count 2` (one Zenoh session for both) THEN two nodes, /px4_I and /px4_I+1, 24 tokens
    each, one zid, and every entity id distinct within it (as rmw_zenoh's ids within a context)."""
    inst = ports.instance(0)
    spawn("sitl", *ports.sitl_args(0), "--count", "2", "--zenoh", router)
    toks = wait_for("48 tokens", lambda: (t := tokens(session, 0)) and len(t) == 48 and t, 60)
    by_ns = {ns: [t for t in toks if t.split("/")[7] == f"%px4_{ns}"] for ns in (inst, inst + 1)}
    assert all(len(v) == 24 for v in by_ns.values()), {k: len(v) for k, v in by_ns.items()}
    assert len({t.split("/")[2] for t in toks}) == 1
    assert len({t.split("/")[4] for t in toks}) == 48
    nodes = [t for t in toks if t.split("/")[5] == "NN"]
    assert sorted(t.split("/")[3] == t.split("/")[4] for t in nodes) == [True, True]     # a node's nid is its id
