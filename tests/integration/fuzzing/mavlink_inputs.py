"""The MAVLink half of the fleet fuzz: random and mutated frames for the vehicle links (MavFuzzer),
never a frame a vehicle of the fleet would obey."""
import math
import random
import struct

from pymavlink.dialects.v20 import common as mavlink

# -- MAVLink: random and mutated frames ------------------------------------------------------------

# Commands the vehicle acts on: with a plausible parameter they would be obeyed (a spoof, not bad
# input), so random commands avoid them; they are sent only with non-finite / out-of-range values.
SUPPORTED_COMMANDS = {17, 20, 21, 22, 176, 400, 410, 511, 512, 519, 520}
ACTUATING = {"SET_ATTITUDE_TARGET", "SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_MODE",
             "MANUAL_CONTROL", "RC_CHANNELS_OVERRIDE", "SET_ACTUATOR_CONTROL_TARGET", "SET_HOME_POSITION",
             "SET_GPS_GLOBAL_ORIGIN"}
MSG_IDS = sorted(mavlink.mavlink_map)
V1_IDS = [i for i in MSG_IDS if i < 256]
UNKNOWN_IDS = [i for i in range(0, 1 << 16, 97) if i not in mavlink.mavlink_map]


def _frame(msgid: int, payload: bytes, sysid: int, compid: int, seq: int, v1: bool = False,
           crc_extra: int | None = None) -> bytes:
    """A MAVLink frame with a correct CRC (for a known id) around an arbitrary payload."""
    if crc_extra is None:
        crc_extra = mavlink.mavlink_map[msgid].crc_extra
    if v1:
        hdr = struct.pack("<BBBBBB", 0xFE, len(payload), seq, sysid, compid, msgid)
    else:
        hdr = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq, sysid, compid, msgid & 0xFFFF, msgid >> 16)
    crc = mavlink.x25crc(hdr[1:] + payload)
    crc.accumulate(struct.pack("B", crc_extra))
    return hdr + payload + struct.pack("<H", crc.crc)


class MavFuzzer:
    """Hostile datagrams for a vehicle with system id `sysid`, of random kinds; `fleet_sysids`: every
    system id of the fleet (a frame one of them would obey is redrawn)."""

    KINDS = ("random_bytes", "random_bytes_stx", "truncated", "corrupted", "random_payload_v2", "random_payload_v1",
             "unknown_id", "mavlink1_heartbeat", "bad_setpoint", "other_system", "bad_command", "concatenated")

    def __init__(self, rng: random.Random, fleet_sysids):
        self.rng = rng
        self.fleet_sysids = frozenset(fleet_sysids)
        self.others = [s for s in range(1, 255) if s not in self.fleet_sysids]
        self.seq = 0
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.filtered = 0

    def _mav(self):
        return mavlink.MAVLink(None, srcSystem=self.rng.randint(1, 255), srcComponent=self.rng.randint(0, 255))

    def _rbytes(self, n: int) -> bytes:
        return self.rng.randbytes(n)

    def _obeyable(self, frame: bytes) -> bool:
        """Would a vehicle of this fleet act on it (a spoof rather than garbage)?"""
        self.parser.buf, self.parser.buf_index = bytearray(), 0
        try:
            msgs = self.parser.parse_buffer(frame) or []
        except Exception:
            self.parser.buf, self.parser.buf_index = bytearray(), 0
            return False
        for m in msgs:
            t = m.get_type()
            target = getattr(m, "target_system", getattr(m, "target", None))      # MANUAL_CONTROL: `target`
            if target not in self.fleet_sysids | {0}:
                continue
            if t in ACTUATING:
                return True
            if t in ("COMMAND_LONG", "COMMAND_INT") and m.command in SUPPORTED_COMMANDS:
                return True
        return False

    def random_payload(self, v1: bool = False) -> bytes:
        for _ in range(20):
            msgid = self.rng.choice(V1_IDS if v1 else MSG_IDS)
            size = mavlink.mavlink_map[msgid].unpacker.size
            n = size if self.rng.random() < 0.6 else self.rng.randint(1, size)
            self.seq = (self.seq + 1) % 256
            frame = _frame(msgid, self._rbytes(n), self.rng.randint(1, 255), self.rng.randint(0, 255), self.seq, v1)
            if not self._obeyable(frame):
                return frame
            self.filtered += 1
        return self._rbytes(40)

    def valid_frame(self, sysid: int) -> bytes:
        mav, r = self._mav(), self.rng.random()
        if r < 0.3:
            return mav.set_attitude_target_encode(0, sysid, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.5).pack(mav)
        if r < 0.5:
            return mav.heartbeat_encode(6, 8, 0, 0, 0, 3).pack(mav)
        return self.random_payload()

    def bad_setpoint(self, sysid: int) -> bytes:
        mav, r = self._mav(), self.rng.random()
        q = [1.0, 0.0, 0.0, 0.0]
        thrust = 0.5
        rates = [0.0, 0.0, 0.0]
        if r < 0.4:
            q = self.rng.choice([[math.nan, 0, 0, 0], [math.inf, 0, 0, 0], [2.0, 0, 0, 0], [0.1, 0.1, 0, 0],
                                 [0, 0, 0, 0], [-math.inf, math.nan, 1e38, -1e38]])
        elif r < 0.7:
            thrust = self.rng.choice([-1.0, 1.5, math.nan, math.inf, -math.inf, 1e38])
        else:
            rates = [self.rng.choice([math.nan, math.inf, -math.inf]), 0.0, 0.0]
        if self.rng.random() < 0.5:
            return mav.set_attitude_target_encode(0, sysid, 1, 0, q, *rates, thrust).pack(mav)
        # position setpoints with non-finite or absurd fields
        x, y, z = self.rng.choice([(math.nan, 0, -2), (math.inf, 0, -2), (0, 0, math.nan), (0, -math.inf, math.nan)])
        return mav.set_position_target_local_ned_encode(0, sysid, 1, 1, 0b110111111000, x, y, z, 0, 0, 0,
                                                        0, 0, 0, 0, 0).pack(mav)

    def bad_command(self, sysid: int) -> bytes:
        mav = self._mav()
        bad = [math.nan, math.inf, -math.inf, 1e38, -1e38]
        r = self.rng.random()
        if r < 0.5:                                             # an unsupported command, garbage params
            cmd = self.rng.choice([c for c in (self.rng.randint(0, 65535) for _ in range(4))
                                   if c not in SUPPORTED_COMMANDS] or [31000])
            params = [self.rng.choice(bad + [self.rng.uniform(-1e6, 1e6)]) for _ in range(7)]
        elif r < 0.7:                                           # arm/disarm with a nonsense param1
            cmd = 400
            params = [self.rng.choice(bad + [3.0, -7.0])] + [self.rng.choice(bad) for _ in range(6)]
        elif r < 0.85:                                          # set mode with non-finite modes
            cmd = 176
            params = [self.rng.choice([1.0, math.nan]), math.nan, self.rng.choice(bad)] + [0.0] * 4
        else:                                                   # message interval, non-finite
            cmd = 511
            params = [self.rng.choice(bad), self.rng.choice(bad)] + [0.0] * 5
        if self.rng.random() < 0.5:
            return mav.command_long_encode(sysid, 1, cmd, 0, *params).pack(mav)
        return mav.command_int_encode(sysid, 1, 0, cmd, 0, 0, *params[:4], 0, 0, params[6]).pack(mav)

    def datagram(self, sysid: int) -> tuple[str, bytes]:
        rng = self.rng
        kind = rng.choice(self.KINDS)
        if kind == "random_bytes":
            return kind, self._rbytes(rng.randint(1, 600))
        if kind == "random_bytes_stx":
            return kind, bytes([rng.choice((0xFD, 0xFE))]) + self._rbytes(rng.randint(1, 300))
        if kind == "truncated":
            f = self.valid_frame(sysid)
            return kind, f[:rng.randint(1, len(f) - 1)]
        if kind == "corrupted":
            b = bytearray(self.valid_frame(sysid))            # one byte: the CRC always catches it
            b[rng.randrange(len(b))] ^= 1 + rng.randrange(255)
            return kind, bytes(b)
        if kind == "random_payload_v2":
            return kind, self.random_payload()
        if kind == "random_payload_v1":
            return kind, self.random_payload(v1=True)
        if kind == "unknown_id":
            self.seq = (self.seq + 1) % 256
            return kind, _frame(rng.choice(UNKNOWN_IDS), self._rbytes(rng.randint(0, 255)), rng.randint(1, 255), 1,
                                self.seq, crc_extra=rng.randrange(256))
        if kind == "mavlink1_heartbeat":
            mav = self._mav()
            return kind, mav.heartbeat_encode(6, 8, 0, 0, 0, 3).pack(mav, force_mavlink1=True)
        if kind == "bad_setpoint":
            return kind, self.bad_setpoint(sysid)
        if kind == "other_system":                                # valid, but for a system not in the fleet
            mav = self._mav()
            other = rng.choice(self.others)
            return kind, mav.set_attitude_target_encode(0, other, 1, 7, [0.7071, 0.7071, 0, 0], 0, 0, 0, 1.0).pack(mav)
        if kind == "bad_command":
            return kind, self.bad_command(sysid)
        parts = [self._rbytes(rng.randint(1, 30)), self.bad_setpoint(sysid), self.random_payload(),
                 self.valid_frame(sysid)[:10], self.bad_command(sysid)]
        rng.shuffle(parts)
        return kind, b"".join(parts)
