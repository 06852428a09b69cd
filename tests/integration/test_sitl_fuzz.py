"""Bad input never stops or corrupts the vehicle: garbage, broken frames, MAVLink 1, other systems,
NaN and out-of-range setpoints, floods. The vehicle keeps real time and keeps flying."""
import math
import random
import socket
import time

from pymavlink.dialects.v20 import common as mavlink

from conftest import next_instance
from mavclient import MavClient


def fuzz_frames(rng, target: int):
    """One datagram of hostile input, of a random kind."""
    mav = mavlink.MAVLink(None, srcSystem=rng.randint(1, 255), srcComponent=rng.randint(0, 255))
    kind = rng.randrange(9)
    if kind == 0:                                              # random bytes
        return bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 300)))
    valid = mav.set_attitude_target_encode(0, target, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.5).pack(mav)
    if kind == 1:                                              # truncated frame
        return valid[:rng.randint(1, len(valid) - 1)]
    if kind == 2:                                              # corrupted byte (CRC fails)
        b = bytearray(valid)
        b[rng.randrange(len(b))] ^= 1 + rng.randrange(255)
        return bytes(b)
    if kind == 3:                                              # MAVLink 1 frame
        return mav.heartbeat_encode(6, 8, 0, 0, 0, 3).pack(mav, force_mavlink1=True)
    if kind == 4:                                              # a setpoint for another system
        return mav.set_attitude_target_encode(0, target + 1, 1, 7, [0.7, 0.7, 0, 0], 0, 0, 0, 1.0).pack(mav)
    if kind == 5:                                              # NaN / inf / non-unit quaternions
        q = rng.choice([[math.nan, 0, 0, 0], [math.inf, 0, 0, 0], [2.0, 0.0, 0.0, 0.0], [0.1, 0.1, 0, 0]])
        return mav.set_attitude_target_encode(0, target, 1, 7, q, 0, 0, 0, 0.5).pack(mav)
    if kind == 6:                                              # thrust out of range
        return mav.set_attitude_target_encode(0, target, 1, 7, [1, 0, 0, 0], 0, 0, 0,
                                              rng.choice([-1.0, 1.5, math.nan])).pack(mav)
    if kind == 7:                                              # random payload, valid CRC
        msg = mav.param_set_encode(target, 1, bytes(rng.getrandbits(8) for _ in range(16)),
                                   rng.uniform(-1e30, 1e30), rng.randint(0, 255))
        return msg.pack(mav)
    cmd = mav.command_long_encode(target, 1, rng.randint(0, 65535), 0,
                                  *[rng.choice([math.nan, math.inf, -1e38, rng.uniform(-1e6, 1e6)]) for _ in range(7)])
    return cmd.pack(mav)                                       # random command ids and params


def test_a_vehicle_under_fuzz_keeps_real_time_and_keeps_flying(spawn):
    inst = next_instance()
    proc = spawn("sitl", "--instance", inst, "--zenoh", "none")
    c = MavClient(14540 + inst, target_sysid=inst + 1)
    try:
        c.connect(10)
        assert c.arm() == 0 and c.takeoff() == 0
        c.wait_text("Takeoff complete", 8)
        c.pump(0.5)
        before = c.last["LOCAL_POSITION_NED"]
        attack = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rng = random.Random(1234)
        ports = (14580 + inst, 18570 + inst)
        t0 = time.monotonic()
        mark = len(c.log)
        sent = 0
        while time.monotonic() - t0 < 6.0:
            for _ in range(40):
                attack.sendto(fuzz_frames(rng, inst + 1), ("127.0.0.1", ports[sent % 2]))
                sent += 1
            c.pump(0.005)
        wall = time.monotonic() - t0
        attack.close()
        atts = [(t, m.time_boot_ms) for t, m in c.log[mark:] if m.get_type() == "ATTITUDE"]
        sim = (atts[-1][1] - atts[0][1]) / 1000.0
        rtf = sim / (atts[-1][0] - atts[0][0])
        # THEN it stayed in real time, in Hold, where it was; it rejected the bad setpoints with one
        # STATUSTEXT per burst, and it still obeys a valid command
        assert sent > 20000 / 6 * wall / 2
        assert rtf >= 0.95
        assert c.last["HEARTBEAT"].custom_mode == (4 << 16) | (3 << 24) and c.last["HEARTBEAT"].base_mode & 128
        after = c.last["LOCAL_POSITION_NED"]
        assert math.dist((before.x, before.y, before.z), (after.x, after.y, after.z)) < 0.05
        rejections = [t for t in c.texts if "rejected" in t]
        print(f"fuzz: {sent} datagrams in {wall:.1f} s ({sent / wall:.0f}/s), rtf {rtf:.3f}, "
              f"drift {math.dist((before.x, before.y, before.z), (after.x, after.y, after.z)) * 1000:.1f} mm, "
              f"{len(rejections)} rejection STATUSTEXTs")
        assert 1 <= len(rejections) <= wall + 1
        assert c.land() == 0
        assert proc.p.poll() is None
    finally:
        c.close()
    assert proc.stop() == 0
