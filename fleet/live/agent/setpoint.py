"""A law's Command as the SET_ATTITUDE_TARGET fields PX4 expects. Pure; frames via flightcore/frames.py."""
from __future__ import annotations

from typing import NamedTuple

from flightcore import frames


class AttitudeTarget(NamedTuple):
    q_ned_frd: tuple          # w, x, y, z
    body_rates_frd: tuple     # rad/s, feed-forward
    thrust: float             # normalized 0..1
    type_mask: int = 0        # nothing ignored


def attitude_target(command, max_thrust_n: float, frd: tuple | None = None) -> AttitudeTarget:
    """frd: (q_ned_frd, body_rates_frd) already made from command (stt_native.follow), else made here."""
    if frd is not None:
        return AttitudeTarget(frd[0], frd[1], min(max(command.u1 / max_thrust_n, 0.0), 1.0))
    ref = command.attitude
    phi, theta, psi = ref.angles
    q = frames.quat_enu_flu_to_ned_frd(frames.quat_from_euler(phi, theta, psi))
    rates = frames.flu_to_frd(frames.body_rates_from_euler_rates(phi, theta, *ref.rates))
    return AttitudeTarget(q, rates, min(max(command.u1 / max_thrust_n, 0.0), 1.0))
