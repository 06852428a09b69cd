"""Telemetry streams and their rates, as PX4 SITL configures them (mavlink_main.cpp, px4-rc.mavlink).

A link runs one of PX4's mavlink instance modes (`mavlink start -m MODE`; `sitl --gcs-mode`,
`--api-mode`), whose stream set and rates are PX4's `Mavlink::configure_streams_to_default()`
(src/modules/mavlink/mavlink_main.cpp), restricted to the messages this vehicle sends. By default
the GCS link (18570+i -> 14550) runs NORMAL with SITL's `mavlink stream -r 50` overrides and the API
link (14580+i -> 14540+i) runs ONBOARD (ROMFS/px4fmu_common/init.d-posix/px4-rc.mavlink); those two
defaults are parameters `SR0_*` (GCS) / `SR1_*` (API), in Hz (0 = off); the payload link
(14280+i -> 14030+i, `--payload-mode`) runs ONBOARD from PX4's table. Clients change a link's
rates at run time with SET_MESSAGE_INTERVAL (0: back to the mode's default); a `Scheduler` (pure)
says which streams are due.
"""
from __future__ import annotations

import dataclasses
import math

from flightcore.paramspec import param

# message, short name, GCS (NORMAL + SITL overrides) Hz, API (ONBOARD) Hz
STREAMS = (
    ("HEARTBEAT", "HB", 1.0, 1.0),
    ("ATTITUDE", "ATT", 50.0, 100.0),
    ("ATTITUDE_QUATERNION", "ATTQ", 50.0, 50.0),
    ("LOCAL_POSITION_NED", "LPOS", 50.0, 30.0),
    ("GLOBAL_POSITION_INT", "GPOS", 50.0, 50.0),
    ("HIGHRES_IMU", "HRIMU", 0.0, 50.0),
    ("ODOMETRY", "ODOM", 0.0, 30.0),
    ("SYS_STATUS", "SYS", 1.0, 5.0),
    ("EXTENDED_SYS_STATE", "ESYS", 1.0, 5.0),
    ("HOME_POSITION", "HOME", 0.5, 0.5),
    ("ATTITUDE_TARGET", "ATTT", 50.0, 10.0),
    ("BATTERY_STATUS", "BAT", 0.5, 0.5),
    ("SYSTEM_TIME", "TIME", 0.0, 1.0),
    ("VFR_HUD", "HUD", 4.0, 10.0),
    ("GPS_RAW_INT", "GPS", 1.0, 10.0),
    ("TIMESYNC", "TSYNC", 0.0, 10.0),      # requests (tc1 = 0): a companion's answers sync the clocks
)
LINKS = ("gcs", "api")
STREAM_NAMES = tuple(name for name, *_ in STREAMS)
GPS_HZ = 10.0       # the simulated GPS's update rate: what PX4's "unlimited" GPS_RAW_INT stream sends

# PX4's configure_streams_to_default() per mode (mavlink_main.cpp), for the messages we send; a
# stream a mode does not list is off; HEARTBEAT is 1 Hz in every mode but IRIDIUM (task_main).
MODE_RATES = {
    "normal": {"ATTITUDE": 15.0, "ATTITUDE_TARGET": 2.0, "BATTERY_STATUS": 0.5, "EXTENDED_SYS_STATE": 1.0,
               "GLOBAL_POSITION_INT": 5.0, "GPS_RAW_INT": 1.0, "HOME_POSITION": 0.5, "LOCAL_POSITION_NED": 1.0,
               "SYS_STATUS": 1.0, "VFR_HUD": 4.0},
    "onboard": {"HIGHRES_IMU": 50.0, "LOCAL_POSITION_NED": 30.0, "ATTITUDE": 100.0, "ODOMETRY": 30.0,
                "ATTITUDE_QUATERNION": 50.0, "ATTITUDE_TARGET": 10.0, "BATTERY_STATUS": 0.5,
                "EXTENDED_SYS_STATE": 5.0, "GLOBAL_POSITION_INT": 50.0, "GPS_RAW_INT": GPS_HZ, "HOME_POSITION": 0.5,
                "SYS_STATUS": 5.0, "SYSTEM_TIME": 1.0, "VFR_HUD": 10.0, "TIMESYNC": 10.0},
    "onboard_low_bandwidth": {"LOCAL_POSITION_NED": 30.0, "ATTITUDE": 20.0, "ODOMETRY": 30.0, "ATTITUDE_TARGET": 2.0,
                              "BATTERY_STATUS": 0.5, "EXTENDED_SYS_STATE": 1.0, "GLOBAL_POSITION_INT": 10.0,
                              "GPS_RAW_INT": GPS_HZ, "HOME_POSITION": 0.5, "SYS_STATUS": 5.0, "VFR_HUD": 4.0,
                              "TIMESYNC": 10.0},
    "extvisionmin": {"LOCAL_POSITION_NED": 30.0, "ATTITUDE": 20.0, "ODOMETRY": 30.0, "ATTITUDE_TARGET": 2.0,
                     "BATTERY_STATUS": 0.5, "EXTENDED_SYS_STATE": 1.0, "GLOBAL_POSITION_INT": 5.0, "GPS_RAW_INT": 1.0,
                     "HOME_POSITION": 0.5, "SYS_STATUS": 5.0, "VFR_HUD": 4.0, "TIMESYNC": 10.0},
    "osd": {"ATTITUDE": 25.0, "ATTITUDE_TARGET": 10.0, "BATTERY_STATUS": 0.5, "EXTENDED_SYS_STATE": 1.0,
            "GLOBAL_POSITION_INT": 10.0, "GPS_RAW_INT": 1.0, "HOME_POSITION": 0.5, "SYS_STATUS": 5.0,
            "SYSTEM_TIME": 1.0, "VFR_HUD": 25.0},
    "config": {"LOCAL_POSITION_NED": 30.0, "ODOMETRY": 30.0, "ATTITUDE": 50.0, "ATTITUDE_QUATERNION": 50.0,
               "ATTITUDE_TARGET": 8.0, "BATTERY_STATUS": 0.5, "EXTENDED_SYS_STATE": 2.0, "GLOBAL_POSITION_INT": 10.0,
               "GPS_RAW_INT": GPS_HZ, "HIGHRES_IMU": 50.0, "HOME_POSITION": 0.5, "SYS_STATUS": 1.0, "SYSTEM_TIME": 1.0,
               "VFR_HUD": 20.0, "TIMESYNC": 10.0},
    "minimal": {"ATTITUDE": 10.0, "EXTENDED_SYS_STATE": 0.1, "GLOBAL_POSITION_INT": 5.0, "GPS_RAW_INT": 0.5,
                "HOME_POSITION": 0.1, "SYS_STATUS": 0.1, "VFR_HUD": 1.0},
    "gimbal": {},           # AUTOPILOT_STATE_FOR_GIMBAL_DEVICE, GIMBAL_DEVICE_SET_ATTITUDE: not ours
    "custom": {},           # "stream nothing": only what a client asks for
    "magic": {},
}
MODES = tuple(MODE_RATES)
# POSITION_TARGET_LOCAL_NED, PX4's rate per mode (mavlink_main.cpp configure_streams_to_default); sent
# only while a navigation mode's position controller flies a setpoint (PX4 publishes it on update),
# so outside the stream table and its SR* parameters
NAV_TARGET_HZ = {"normal": 1.5, "onboard": 10.0, "onboard_low_bandwidth": 10.0, "config": 10.0}
# px4-rc.mavlink: GCS link no -m, API link -m onboard, payload link (14280+i -> 14030+i) -m onboard
DEFAULT_MODES = {"gcs": "normal", "api": "onboard", "payload": "onboard"}


def _fields():
    out = []
    for name, short, gcs_hz, api_hz in STREAMS:
        for link, idx, hz in (("gcs", 0, gcs_hz), ("api", 1, api_hz)):
            out.append((f"{link}_{name.lower()}_hz", float,
                        param(hz, "Hz", 0.0, 1000.0, f"{name} rate on the {link.upper()} link", px4=f"SR{idx}_{short}")))
    return out


StreamRates = dataclasses.make_dataclass("StreamRates", _fields(), frozen=True)
StreamRates.__doc__ = "Default telemetry rates per link (Hz, 0 = off), PX4 SITL's."


def default_rates(rates, link: str) -> dict[str, float]:
    """The SR0_* / SR1_* parameters: the link's rates in its PX4 SITL default mode."""
    return {name: getattr(rates, f"{link}_{name.lower()}_hz") for name, *_ in STREAMS}


def mode_rates(mode: str, rates, link: str) -> dict[str, float]:
    """A link's default rates in `mode`: the SR parameters in the link's PX4 SITL default mode (NORMAL
    plus px4-rc.mavlink's 50 Hz overrides on the GCS link, ONBOARD on the API link), PX4's table
    otherwise (px4-rc.mavlink overrides only the GCS link's NORMAL streams). The payload link has no
    SR parameters (they are the first two links'): PX4's table in every mode."""
    if link in LINKS and mode == DEFAULT_MODES[link]:
        return default_rates(rates, link)
    out = dict.fromkeys(STREAM_NAMES, 0.0)
    out["HEARTBEAT"] = 1.0
    out.update(MODE_RATES[mode])
    return out


class Scheduler:
    """Which streams of one link are due. Intervals in sim seconds; state is the next due time,
    kept as a whole number k of periods (k / hz), so a stream's instants are exact multiples of its
    period: two vehicles stepped to the same instants send on the same tick (lockstep needs it)."""

    def __init__(self, rates_hz: dict[str, float]):
        self.rates_hz = dict(rates_hz)
        self.next_due = {name: 0.0 for name in self.rates_hz}
        self._k = {name: 0 for name in self.rates_hz}
        self.earliest = 0.0            # min of next_due over the active streams: one test per tick
        self._active = self._streams_on()   # due() looks at these only (a link has ~20 streams, 2-7 on)
        self._group = None             # handed's last (active list, names, group)

    def _streams_on(self) -> list[str]:
        return [name for name, hz in self.rates_hz.items() if hz > 0.0]     # rates_hz's order: due's order

    @property
    def streams_on(self) -> tuple[str, ...]:
        """The streams with a rate, in due()'s order."""
        return tuple(self._active)

    def set_rate(self, name: str, hz: float, now: float) -> None:
        """New rate from `now`, phase-aligned to multiples of the period in sim time, so streams of
        the same rate go out on the same tick (a client pairing them sees one instant)."""
        self.rates_hz[name] = hz
        self._active = self._streams_on()
        if hz > 0:
            self._k[name] = math.ceil(now * hz - 1e-9)
            self.next_due[name] = self._k[name] / hz
        else:
            self.next_due[name] = now
        self.earliest = min(self.earliest, self.next_due[name])

    def handed(self, names) -> tuple:
        """The active streams among `names`, in due()'s order, each as (name, hz, k): what
        sitl/native/batch_links.py hands to C, which sends each on its own ticks (k / hz) and reports
        back with take_ks."""
        cached = self._group
        if cached is not None and cached[0] is self._active and cached[1] is names:
            group = cached[2]
        else:                      # ~100 times a second per vehicle: computed again only after set_rate
            group = tuple(name for name in self._active if name in names)
            self._group = (self._active, names, group)
        k = self._k
        return tuple((name, self.rates_hz[name], k.get(name, 0)) for name in group)

    def earliest_except(self, names) -> float:
        """The earliest next_due of the active streams not in `names` (inf when none)."""
        return min((self.next_due[name] for name in self._active if name not in names), default=math.inf)

    def take_ks(self, names, ks) -> None:
        """After `names` were sent elsewhere with due()'s own advance: their k (in `ks`), next_due and
        the earliest, as due() would have left them."""
        for name, k in zip(names, ks):
            self._k[name] = k
            self.next_due[name] = k / self.rates_hz[name]
        self._refresh_earliest()

    def _refresh_earliest(self) -> None:
        self.earliest = min(map(self.next_due.__getitem__, self._active)) if self._active else math.inf

    def due(self, now: float) -> list[str]:
        if now < self.earliest:
            return []
        out, rates, next_due = [], self.rates_hz, self.next_due
        for name in self._active:
            if now >= next_due[name]:
                hz = rates[name]
                k = self._k.get(name, 0) + 1
                # late by less than a period: keep the phase (the rate holds under jitter);
                # later than that (a stall): resume from now rather than bursting to catch up
                if k / hz <= now - 1.0 / hz:
                    k = math.ceil(now * hz - 1e-9)
                    k = k + 1 if k / hz <= now else k
                self._k[name] = k
                next_due[name] = k / hz
                out.append(name)
        self._refresh_earliest()
        return out
