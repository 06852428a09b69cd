"""The live fleet's log formats, written by one process and read by another (`fleet report`).

`uav<I>.csv`, one row per setpoint an agent sends: its clocks (wall, the vehicle's sim time, the
mission time), phase and role, its own state (ENU m, m/s; Euler angles and rates, rad, rad/s), the
reference angles and thrust it commanded, its reference position, the formation error e = (p_l -
p) - d, the offset d(t) in ENU (a heading-frame follower's: the Rz(psi_l) d_h it flew), and the
leader sample's age at the instant the setpoint is for (ms).
"""
from __future__ import annotations

CSV_COLUMNS = ("wall_s", "sim_s", "mission_t_s", "phase", "role", "x", "vx", "y", "vy", "z", "vz", "phi",
               "phi_rate", "theta", "theta_rate", "psi", "psi_rate", "phi_d", "theta_d", "psi_d", "thrust_n",
               "ref_x", "ref_y", "ref_z", "ex", "ey", "ez", "dx", "dy", "dz", "latency_ms")
