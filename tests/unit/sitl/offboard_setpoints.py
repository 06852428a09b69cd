"""Offboard attitude setpoints for a Vehicle in the sitl unit tests, handed over as sitl/mav/endpoint.py does."""
import math

from flightcore import frames
from sitl.vehicle import setpoints
from sitl.vehicle.vehicle import Vehicle


def deliver(v: Vehicle, t: float, i: int, thrust_factor: float) -> None:
    """A SET_ATTITUDE_TARGET for us, as sitl/mav/endpoint.py hands it over."""
    phi, theta, psi = 0.05 * math.sin(4 * t + i), 0.04 * math.cos(3 * t), math.pi - 0.3 + 0.8 * t
    q = frames.quat_enu_flu_to_ned_frd(frames.quat_from_euler(phi, theta, psi))
    rates = frames.flu_to_frd(frames.body_rates_from_euler_rates(phi, theta, 0.2 * math.cos(4 * t),
                                                                 -0.12 * math.sin(3 * t), 0.8))
    thrust = thrust_factor * v.hover_thrust_n / v.config.thrust.max_thrust_n
    mask = 7 if i == 1 else 0
    sender_s = round(v.t * 1000) / 1000.0
    if v.take_attitude_target(q, rates, thrust, mask, sender_s):
        return
    sp = setpoints.attitude_setpoint(tuple(q), rates, thrust, mask, v.config.thrust.max_thrust_n, None)
    v.handle_attitude_setpoint(sp, sender_s)
