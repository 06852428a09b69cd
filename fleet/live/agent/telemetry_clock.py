"""What an agent keeps between telemetry frames: the wall time its vehicle's samples were taken
(the clock offset of the least-delayed sample of the last CLOCK_WINDOW_S) and the two newest IMU samples,
from which each ODOMETRY gets its specific force; the estimate of an ODOMETRY follows from them
(estimate.from_telemetry). Pure Python, no I/O: the reference for the C one
(telemetry_kernel.py NativeClock, the same floats), and the one that runs without a compiler.
"""
from __future__ import annotations

from collections import deque

from fleet.live.agent.estimate import from_telemetry

# The window outlasts a vehicle's longest kept backlog: sitl/loop/pacing.py drops a lag beyond
# MAX_LAG_S (1 s) and drains a smaller one at CATCHUP_SPEED (2x), in as long again, so the samples
# from before a freeze stay in the window until the vehicle has caught up. A 1-s window let them
# go mid catch-up after a 500 ms freeze: the stamps jumped ahead of the state by the lag left (80 ms)
# and a follower's reference with them (0.1 m on the circle).
CLOCK_WINDOW_S = 2.5
# A sample this much later than the current offset is from a vehicle that restarted or dropped its
# backlog (a lag over MAX_LAG_S, plus transport): its clock is learnt anew from it.
CLOCK_JUMP_S = 1.5
IMU_EXTRAPOLATION_S = 0.02


class TelemetryClock:
    def __init__(self, gravity: float):
        self.gravity = gravity
        self.sim_clock = False                        # lockstep: samples are stamped and read at their sim time
        self.imu_prev: tuple | None = None            # (t, specific force FRD) of the two newest IMU samples
        self.imu_last: tuple | None = None
        self.clock_offset_s: float | None = None     # wall - sim (see stamp())
        self._offsets: deque = deque()                # (arrival, offset), increasing offsets: a min-queue

    def reset(self) -> None:
        self._offsets.clear()
        self.clock_offset_s = None
        self.imu_prev = self.imu_last = None

    def imu(self, time_usec, specific_force_frd) -> None:
        self.imu_prev, self.imu_last = self.imu_last, (time_usec * 1e-6, tuple(specific_force_frd))

    def odometry(self, time_usec, pos_ned, q_ned_frd, vel_frd, rates_frd, now: float):
        """An ODOMETRY read at wall time now: its OwnEstimate."""
        sim = time_usec * 1e-6
        stamp, rx = (sim, sim) if self.sim_clock else (self.stamp(sim, now), now)   # lockstep: the vehicles' clock
        return from_telemetry(pos_ned, q_ned_frd, vel_frd, rates_frd, self.imu_at(sim), self.gravity, sim, stamp, rx)

    def imu_at(self, t: float) -> tuple:
        """The specific force at time t, interpolated (or extrapolated up to 20 ms) from the two
        newest HIGHRES_IMU samples: ODOMETRY and HIGHRES_IMU need not share a tick."""
        if self.imu_last is None:
            return (0.0, 0.0, -self.gravity)
        t1, f1 = self.imu_last
        if self.imu_prev is None or t1 <= self.imu_prev[0]:
            return f1
        t0, f0 = self.imu_prev
        w = max(-1.0, min((t - t1) / (t1 - t0), IMU_EXTRAPOLATION_S / (t1 - t0)))
        return (f1[0] + w * (f1[0] - f0[0]), f1[1] + w * (f1[1] - f0[1]), f1[2] + w * (f1[2] - f0[2]))

    def stamp(self, sim_time_s: float, arrival_wall_s: float) -> float:
        """The wall time a telemetry sample was taken: its sim time plus the wall - sim offset of the
        least-delayed sample of the last CLOCK_WINDOW_S. Samples that arrive in a burst after a
        stall, and a vehicle catching up after its own, get their true, older stamps; a vehicle
        clock that jumped (a restart, a dropped backlog) is learnt anew at once."""
        offset = arrival_wall_s - sim_time_s
        q = self._offsets
        if q and offset > q[0][1] + CLOCK_JUMP_S:    # the vehicle's clock went back or skipped
            q.clear()
        while q and q[-1][1] >= offset:
            q.pop()
        q.append((arrival_wall_s, offset))
        while arrival_wall_s - q[0][0] > CLOCK_WINDOW_S:
            q.popleft()
        self.clock_offset_s = q[0][1]
        return sim_time_s + self.clock_offset_s


class ClockedLink:
    """What a vehicle link (mavlink_io.VehicleLink, px4zenoh_io.Px4ZenohLink) shows of its
    `telemetry_clock`: this module's TelemetryClock or its C twin."""

    telemetry_clock: TelemetryClock
    home_wait_s: float          # how long the vehicle's home may take to come once asked for

    @property
    def sim_clock(self) -> bool:
        """Lockstep: samples are stamped and read at their sim time."""
        return self.telemetry_clock.sim_clock

    @sim_clock.setter
    def sim_clock(self, on: bool) -> None:
        self.telemetry_clock.sim_clock = on

    @property
    def imu_prev(self) -> tuple | None:
        return self.telemetry_clock.imu_prev

    @property
    def imu_last(self) -> tuple | None:
        return self.telemetry_clock.imu_last

    @property
    def clock_offset_s(self) -> float | None:
        return self.telemetry_clock.clock_offset_s

    def reset_clock(self) -> None:
        self.telemetry_clock.reset()
