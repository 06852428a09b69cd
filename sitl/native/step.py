"""The inner tick of a vehicle, once its controller has chosen the thrust u1 and the attitude
reference: attitude control (36)-(44) -> plant step (mixer, RK4 of (7), ground).

Two engines compute the same numbers:

* `python_tick`: the reference, the pure functions of flightcore/control/attitude.py and flightcore/dynamics/plant.py;
* `NativeTick`: sitl/native/vehicle_kernel.c, the same chain line for line in C with strict IEEE
  arithmetic. It reproduces `python_tick` bit for bit (tests/unit/sitl/test_tick.py) at about a fifth of
  the CPU (12.3 -> 2.5 us a step, the ctypes call included). Its fast path (sitl/native/fast_path.py, for
  Vehicle.step in steady offboard attitude flight) also takes setpoints into the fit
  (`take_setpoint`), extrapolates it (`fast_step`) and gives the telemetry values
  (`telemetry_values`) in C, and keeps the state in its buffer between steps, which spares the
  packing and the PlantState.

`make_tick` picks one: "c" (or an error naming why not), "python", or "auto" (C when a compiler
is there, else Python). The C kernel has neither a rotor lag nor an estimator: a vehicle with either
(VehicleConfig.realism) runs the Python tick, `estimated_tick` with non-ideal sensors (its attitude
control flies on the estimate, its plant moves the truth), and "c" is refused.
"""
from __future__ import annotations

import ctypes
import struct
from pathlib import Path

from flightcore.control.attitude import AttitudeReference, attitude_control
from flightcore.control.refderiv import WINDOW, EstimatorState, Sample
from flightcore.dynamics.plant import Plant, PlantState, plant_step
from flightcore.vehicle_params import AttitudeGains
from flightlink.native import build as native_build
from flightlink.native.build import KernelUnavailable, bind
from flightlink.native.frame_kind import UDP_BUFFER

SOURCE = Path(__file__).resolve().parent / "vehicle_kernel.c"
_P, _I, _D = native_build.PTR, ctypes.c_int, ctypes.c_double
SIGNATURES = {                   # vehicle_kernel.c's (and its headers') functions: (restype, argtypes)
    "vehicle_tick": (None, (_P, _P, _D)),
    "vehicle_fast_step": (_D, (_P, _P, _P)),
    "vehicle_fast_setpoint": (_I, (_P, _P)),
    "vehicle_telemetry": (_I, (_P, _P, _P)),
    "vehicle_telemetry_frames": (_I, (_P, _P, _P, _I, _P, _P)),
    "vehicle_stream_frames": (_I, (_P, _P, _P, _P, _I, _P, _P)),
    "vehicle_fast_batch": (_I, (_P, _P, _P)),                       # sitl/native/batch.py's
    "vehicle_batch_read": (_I, (_P, _P, ctypes.c_int32, _P, _P)),
    "vehicle_batch_run": (_I, (_P, _P, _P, _P, _P, _P)),
    **UDP_BUFFER,
}
ENGINES = ("auto", "c", "python")
ZERO_TORQUES = (0.0, 0.0, 0.0)
_IN = struct.Struct("=28d")      # the kernel's io layout, documented in vehicle_kernel.c
_OUT = struct.Struct("=36d")
_FIT = struct.Struct("=13d")     # the fit vehicle_fast_step flies (sitl/native/setpoint_fit.h has the layout)
_WINDOW = struct.Struct("=39d")  # [22..60]: the window (count, with rates, 5 samples), the thrust, max thrust
_FLOWN = struct.Struct("=9d")    # [13..21]: the reference the last fast step flew
_SETPOINT = struct.Struct("=11d")
_TELEMETRY = struct.Struct("=27d")   # vehicle_telemetry's out (sitl/native/telemetry_values.h)
FRAMES_BYTES = 8 * 267               # vehicle_telemetry_frames' out: room for 8 frames of the longest payload
FIT_LEN = 63
SAMPLE_AT, SAMPLE_LEN = 24, 7


def python_tick(state: PlantState, u1: float, ref: AttitudeReference | None, force_n, dt: float, plant: Plant,
                gains: AttitudeGains) -> tuple[PlantState, float | None]:
    """New plant state and the touchdown speed (m/s) if the vehicle touched down in this tick."""
    torques = ZERO_TORQUES if ref is None else attitude_control(state.chi, ref, state.omega_r, gains,
                                                                plant.coefficients)
    new, events = plant_step(state, (u1,) + torques, force_n, dt, plant)
    return new, events.touchdown_speed_m_s


def estimated_tick(state: PlantState, seen_chi, u1: float, ref: AttitudeReference | None, force_n, dt: float,
                   plant: Plant, gains: AttitudeGains) -> tuple[PlantState, float | None]:
    """`python_tick` with the attitude law on the state the vehicle believes (seen_chi, its estimate)
    instead of the true one: PX4's controllers fly on the EKF's output."""
    torques = ZERO_TORQUES if ref is None else attitude_control(seen_chi, ref, state.omega_r, gains,
                                                                plant.coefficients)
    new, events = plant_step(state, (u1,) + torques, force_n, dt, plant)
    return new, events.touchdown_speed_m_s


class NeedsPython(KernelUnavailable):
    """The vehicle needs what only the Python tick has (a rotor lag, an estimator)."""


class _Params(ctypes.Structure):
    _c_struct_ = ("VehicleParams", "sitl/native/vehicle_kernel.c")     # checked by tests/unit/test_struct_layouts.py
    _fields_ = [(name, ctypes.c_double) for name in (
        "inv_mass", "gravity", "roll_coupling", "pitch_coupling", "yaw_coupling", "roll_gyro", "pitch_gyro",
        "inv_ixx", "inv_iyy", "inv_izz", "ixx", "iyy", "izz", "k7", "k8", "k9", "k10", "k11", "k12",
        "feedforward", "mixer", "thrust_factor", "drag_factor", "arm_length", "w_min", "w_max", "ground")]


class NativeTick:
    """`python_tick` in C for one vehicle's plant and gains. Holds its own io buffer, so one
    instance per vehicle (a sitl process steps its vehicles one after another)."""

    def __init__(self, plant: Plant, gains: AttitudeGains):
        lib = native_build.load(SOURCE)
        fn = bind(lib, "vehicle_tick", SIGNATURES, checked=True)     # once a slow step: dt a Python float
        c, m = plant.coefficients, plant.mixer
        self._params = _Params(c.inv_mass, c.gravity, c.roll_coupling, c.pitch_coupling, c.yaw_coupling,
                               c.roll_gyro, c.pitch_gyro, c.inv_ixx, c.inv_iyy, c.inv_izz, c.ixx, c.iyy, c.izz,
                               gains.k7, gains.k8, gains.k9, gains.k10, gains.k11, gains.k12,
                               float(gains.feedforward), float(m.enabled), m.thrust_factor, m.drag_factor,
                               m.arm_length_m, m.rotor_speed_min_rad_s ** 2, m.rotor_speed_max_rad_s ** 2,
                               float(plant.ground))
        self._io = (ctypes.c_double * (_OUT.size // 8))()
        self._fn, self._io_ptr, self._params_ptr = fn, ctypes.addressof(self._io), ctypes.addressof(self._params)
        # The calls of every step and message take ready pointers (native_build.bind says why);
        # the fast step's times go in its buffer.
        fast, take, values = (bind(lib, name, SIGNATURES) for name in (
            "vehicle_fast_step", "vehicle_fast_setpoint", "vehicle_telemetry"))
        self._values, self._telemetry = values, (ctypes.c_double * (_TELEMETRY.size // 8))()
        self._frames, self._stream_frames = (bind(lib, name, SIGNATURES) for name in (
            "vehicle_telemetry_frames", "vehicle_stream_frames"))
        self._frame_spec, self._frame_out = (ctypes.c_double * 4)(), ctypes.create_string_buffer(FRAMES_BYTES)
        self._frame_spec_ref, self._frame_out_ref = (ctypes.c_void_p(ctypes.addressof(x))
                                                     for x in (self._frame_spec, self._frame_out))
        self._constants_key = self._constants = None
        self._fit = (ctypes.c_double * FIT_LEN)()
        self._sp = (ctypes.c_double * (_SETPOINT.size // 8))()
        self._fast, self._take = fast, take
        self._io_ref, self._params_ref, self._fit_ref, self._sp_ref = (
            ctypes.c_void_p(ctypes.addressof(x)) for x in (self._io, self._params, self._fit, self._sp))
        self._held = None               # the PlantState io holds (the last result)
        self.fit_ref = self._fit_ref    # where the fit is (sitl/native/link_reader.py takes setpoints into it)

    def __call__(self, state: PlantState, u1: float, ref: AttitudeReference | None, force_n,
                 dt: float) -> tuple[PlantState, float | None]:
        io = self._io
        if ref is None:
            _IN.pack_into(io, 0, *state.chi, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, u1, state.omega_r,
                          *force_n, float(state.landed), 0.0)
        else:
            _IN.pack_into(io, 0, *state.chi, *ref.angles, *ref.rates, *ref.accels, u1, state.omega_r, *force_n,
                          float(state.landed), 1.0)
        self._fn(self._io_ptr, self._params_ptr, dt)
        touchdown = io[35]
        return self.state(), touchdown if touchdown >= 0.0 else None

    # -- the offboard attitude fast path (Vehicle.step): the state stays in io between steps ---------

    def holds(self, state: PlantState) -> bool:
        """Whether io holds `state` (the last tick's result), so the fast path may step on from it."""
        return state is self._held

    def enter_fast(self, est: EstimatorState, u1: float, max_thrust_n: float, max_extrapolation_s: float,
                   max_lookback_s: float) -> None:
        """Fly the setpoint fit of `est` (refderiv's, at its newest sample's time) with thrust u1; the
        window goes along, so `take_setpoint` goes on from it."""
        fitted, samples = est.fitted, est.samples
        _FIT.pack_into(self._fit, 0, *fitted.angles, *fitted.rates, *fitted.accels, samples[-1].t, u1,
                       max_extrapolation_s, max_lookback_s)
        window = []
        for s in samples:
            window += (s.t, *s.angles, *(s.rates or (0.0, 0.0, 0.0)))
        window += [0.0] * (SAMPLE_LEN * (WINDOW - len(samples)))
        _WINDOW.pack_into(self._fit, 22 * 8, float(len(samples)), float(samples[-1].rates is not None), *window,
                          0.0, max_thrust_n)

    def take_setpoint(self, q, rates, thrust: float, type_mask: int, sender_time_s: float,
                      t_now: float) -> float | None:
        """A SET_ATTITUDE_TARGET's fields (NED/FRD) into the fit, as sitl/vehicle/setpoints.py attitude_setpoint
        and Vehicle.handle_attitude_setpoint would take them: the thrust (N), or None if the Python
        path must (another mask, or a value it rejects); then nothing changed."""
        _SETPOINT.pack_into(self._sp, 0, *q, *rates, thrust, type_mask, sender_time_s, t_now)
        return self._fit[59] if self._take(self._fit_ref, self._sp_ref) else None

    def telemetry_values(self, constants: tuple) -> tuple | None:
        """The telemetry values of the state in io (ideal sensors; telemetry_values.h has the
        layout): a tuple of 27 floats, or None when the Python path must compute them.
        constants: gravity, home altitude AMSL, magnetic field ENU, sea-level Pa (the same tuple
        each time: it is copied into C once)."""
        if constants is not self._constants_key:
            self._constants_key = constants
            self._constants = (ctypes.c_double * len(constants))(*constants)
        if not self._values(self._io_ref, self._constants, self._telemetry):
            return None
        return _TELEMETRY.unpack_from(self._telemetry)

    def telemetry_frames(self, constants: tuple, kinds, n: int, time_usec: int, seq: int, sysid: int,
                         compid: int) -> bytes | None:
        """The MAVLink 2 frames of n kinds (sitl/native/telemetry.py's table, a pointer) from the
        state in io, seq, seq+1, ...: one datagram's bytes, or None for the Python path."""
        self._frame_args(constants, time_usec, seq, sysid, compid)
        size = self._frames(self._io_ref, self._constants, kinds, n, self._frame_spec_ref, self._frame_out_ref)
        return self._frame_out.raw[:size] if size > 0 else None

    def stream_frames(self, constants: tuple, kinds, n: int, time_usec: int, seq: int, sysid: int,
                      compid: int) -> bytes | None:
        """telemetry_frames for any kinds C frames (kinds: an array of n WriteKind pointers), the GCS
        streams' values from the fit too (stream_values.h): the frames a batch member's step sends."""
        self._frame_args(constants, time_usec, seq, sysid, compid)
        size = self._stream_frames(self._io_ref, self._fit_ref, self._constants, kinds, n, self._frame_spec_ref,
                                   self._frame_out_ref)
        return self._frame_out.raw[:size] if size > 0 else None

    def _frame_args(self, constants: tuple, time_usec: int, seq: int, sysid: int, compid: int) -> None:
        if constants is not self._constants_key:
            self._constants_key = constants
            self._constants = (ctypes.c_double * len(constants))(*constants)
        spec = self._frame_spec
        spec[0], spec[1], spec[2], spec[3] = time_usec, seq, sysid, compid

    def estimator_state(self) -> EstimatorState:
        """The window and fit in the kernel, as refderiv's state."""
        fit = self._fit
        n, with_rates = int(fit[22]), fit[23] != 0.0
        samples = []
        for i in range(n):
            at = SAMPLE_AT + SAMPLE_LEN * i
            rates = tuple(fit[at + 4:at + 7]) if with_rates else None
            samples.append(Sample(fit[at], tuple(fit[at + 1:at + 4]), rates))
        return EstimatorState(tuple(samples), AttitudeReference(tuple(fit[0:3]), tuple(fit[3:6]), tuple(fit[6:9])))

    def flown_reference(self) -> AttitudeReference:
        """The reference the last fast step flew (refderiv.estimate of its fit at that step's time)."""
        r = _FLOWN.unpack_from(self._fit, 13 * 8)
        return AttitudeReference(r[0:3], r[3:6], r[6:9])

    def set_flown_reference(self, ref: AttitudeReference) -> None:
        """The reference `flown_reference` gives until the next fast step flies its own."""
        _FLOWN.pack_into(self._fit, 13 * 8, *ref.angles, *ref.rates, *ref.accels)

    def fast_step(self, t_now: float, dt: float) -> float:
        """One tick on the fit's reference at t_now: the touchdown speed, -2 (landed) or -1."""
        fit = self._fit
        fit[61] = t_now
        fit[62] = dt
        return self._fast(self._io_ref, self._params_ref, self._fit_ref)

    def buffer_addresses(self) -> tuple[int, int, int]:
        """The addresses of io, the params and the fit (sitl/native/batch.py steps them in C)."""
        return self._io_ptr, self._params_ptr, ctypes.addressof(self._fit)

    def setpoint_thrust_n(self) -> float:
        """The last setpoint's thrust (N) the fit took."""
        return self._fit[59]

    def fit_u1(self) -> float:
        """The thrust u1 (N) the fast path flies: the last setpoint's, clamped (the fit's [10])."""
        return self._fit[10]

    def realised_u1(self) -> float:
        """The thrust u1 the last tick realised (N): the state's u[0], without unpacking it."""
        return self._io[28]

    def state(self) -> PlantState:
        """The state in io (after a tick, or after fast steps, which the vehicle reads it from)."""
        out = _OUT.unpack_from(self._io)
        self._held = state = PlantState(out[0:12], out[26] != 0.0, out[22], out[28:32], out[32:35])
        return state


def make_tick(plant: Plant, gains: AttitudeGains, engine: str = "auto", realism: str | None = None):
    """A tick(state, u1, ref, force_n, dt) -> (PlantState, touchdown) for this plant and gains.
    realism: what the vehicle has that the C kernel lacks (None: nothing), which forces Python."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if realism is not None:
        if engine == "c":
            raise NeedsPython(f"the C kernel has no rotor lag and no estimator ({realism}); use --engine auto or python")
        return lambda state, u1, ref, force_n, dt: python_tick(state, u1, ref, force_n, dt, plant, gains)
    if engine != "python":
        try:
            return NativeTick(plant, gains)
        except (KernelUnavailable, OSError):
            if engine == "c":
                raise
    return lambda state, u1, ref, force_n, dt: python_tick(state, u1, ref, force_n, dt, plant, gains)
