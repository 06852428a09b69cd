/* One onboard tick of a sitl vehicle after its controller chose the thrust and the attitude
 * reference, in C: attitude (36)-(44) -> mixer (6) -> RK4 of (7) -> ground -> acceleration.
 *
 * It mirrors the Python chain line for line (flightcore/control/attitude.py attitude_control, flightcore/dynamics/plant.py
 * plant_step with flightcore/dynamics/mixer.py, flightcore/dynamics/rk4.py, flightcore/dynamics/model.py and flightcore/dynamics/ground.py): same expressions
 * in the same order, Python's min/max and float % semantics, built with strict IEEE arithmetic. It
 * reproduces the Python chain bit for bit (tests/unit/sitl/test_tick.py). sitl/native/step.py loads it. Beside
 * it: the setpoint fit (setpoint_fit.h), the telemetry values (telemetry_values.h) and frames
 * (telemetry_frames.h) of the fast path.
 *
 * io (doubles), in:  [0..11] chi, [12..14] reference angles, [15..17] their rates, [18..20] their
 *                    accelerations, [21] u1 (N, clamped), [22] Omega_r of the last step, [23..25]
 *                    world force (N), [26] landed (0/1), [27] a reference is flown (0/1)
 *               out: [0..11] chi, [22] Omega_r of this step, [26] landed, [28..31] realised u,
 *                    [32..34] world acceleration, [35] touchdown speed (m/s, -1 when none)
 * vehicle_fast_step (below) fills [12..21], [23..25] and [27] itself and ticks.
 */
#define _GNU_SOURCE                  /* recvmmsg (link_read.h) */
#include <math.h>
#include <time.h>

#include "batch_telemetry.h"
#include "frames.h"
#include "link_read.h"
#include "pyfloat.h"
#include "setpoint_fit.h"
#include "telemetry_frames.h"
#include "telemetry_values.h"

typedef struct {
    double inv_mass, gravity, roll_coupling, pitch_coupling, yaw_coupling, roll_gyro, pitch_gyro;
    double inv_ixx, inv_iyy, inv_izz, ixx, iyy, izz;
    double k7, k8, k9, k10, k11, k12, feedforward;
    double mixer, thrust_factor, drag_factor, arm_length, w_min, w_max, ground;
} VehicleParams;

static inline void deriv(const double *x, const double *u, double omega_r, const double *f,
                         const VehicleParams *p, double *k) {
    double phi = x[6], phid = x[7], th = x[8], thd = x[9], psi = x[10], psid = x[11];
    double cphi = cos(phi), sphi = sin(phi), cth = cos(th), sth = sin(th), cpsi = cos(psi), spsi = sin(psi);
    double thrust = u[0] * p->inv_mass;
    k[0] = x[1];
    k[1] = (cphi * sth * cpsi + sphi * spsi) * thrust + f[0] * p->inv_mass;
    k[2] = x[3];
    k[3] = (cphi * sth * spsi - sphi * cpsi) * thrust + f[1] * p->inv_mass;
    k[4] = x[5];
    k[5] = (cphi * cth) * thrust - p->gravity + f[2] * p->inv_mass;
    k[6] = phid;
    k[7] = thd * psid * p->roll_coupling - p->roll_gyro * thd * omega_r + u[1] * p->inv_ixx;
    k[8] = thd;
    k[9] = psid * phid * p->pitch_coupling + p->pitch_gyro * phid * omega_r + u[2] * p->inv_iyy;
    k[10] = psid;
    k[11] = thd * phid * p->yaw_coupling + u[3] * p->inv_izz;
}

/* (40)-(41) for one axis: I (-k_rate e_2 - f + chi_bar' - e_1) */
static inline double axis(double angle, double rate, double ref, double ref_rate, double ref_acc, double ka,
                          double kb, double f, double inertia) {
    double e1 = wrap_pi(angle - ref);                 /* (37) */
    double virtual_rate = -ka * e1 + ref_rate;        /* (38) */
    double e2 = rate - virtual_rate;                  /* (39) */
    double virtual_rate_dot = -ka * (rate - ref_rate) + ref_acc;
    return inertia * (-kb * e2 - f + virtual_rate_dot - e1);
}

void vehicle_tick(double *io, const VehicleParams *p, double dt) {
    double *x = io, *f = io + 23;
    double omega_r = io[22];
    double uc[4] = {io[21], 0.0, 0.0, 0.0};
    if (io[27] != 0.0) {                              /* attitude control (36)-(44) */
        double r0 = 0.0, r1 = 0.0, r2 = 0.0, a0 = 0.0, a1 = 0.0, a2 = 0.0;
        if (p->feedforward != 0.0) { r0 = io[15]; r1 = io[16]; r2 = io[17]; a0 = io[18]; a1 = io[19]; a2 = io[20]; }
        double f1 = x[9] * x[11] * p->roll_coupling - p->roll_gyro * x[9] * omega_r;
        double f2 = x[11] * x[7] * p->pitch_coupling + p->pitch_gyro * x[7] * omega_r;
        double f3 = x[9] * x[7] * p->yaw_coupling;
        uc[1] = axis(x[6], x[7], io[12], r0, a0, p->k7, p->k8, f1, p->ixx);
        uc[2] = axis(x[8], x[9], io[13], r1, a1, p->k9, p->k10, f2, p->iyy);
        uc[3] = axis(x[10], x[11], io[14], r2, a2, p->k11, p->k12, f3, p->izz);
    }
    double u[4] = {uc[0], uc[1], uc[2], uc[3]};
    omega_r = 0.0;
    if (p->mixer != 0.0) {                            /* mixer (6) */
        double total = uc[0] / p->thrust_factor;
        double roll = uc[1] / (p->arm_length * p->thrust_factor);
        double pitch = uc[2] / (p->arm_length * p->thrust_factor);
        double yaw = uc[3] / p->drag_factor;
        double pair13 = 0.5 * (total + yaw), pair24 = 0.5 * (total - yaw);
        double w[4] = {0.5 * (pair13 + roll), 0.5 * (pair24 + pitch), 0.5 * (pair13 - roll), 0.5 * (pair24 - pitch)};
        double o[4];
        for (int j = 0; j < 4; j++) o[j] = sqrt(py_min(py_max(w[j], p->w_min), p->w_max));
        omega_r = o[0] + o[2] - o[1] - o[3];
        double w1 = o[0] * o[0], w2 = o[1] * o[1], w3 = o[2] * o[2], w4 = o[3] * o[3];
        double b = p->thrust_factor, l = p->arm_length, d = p->drag_factor;
        u[0] = b * (w1 + w2 + w3 + w4);
        u[1] = l * b * (w1 - w3);
        u[2] = l * b * (w2 - w4);
        u[3] = d * (w1 + w3 - w2 - w4);
    }
    double k1[12], k2[12], k3[12], k4[12], y[12];    /* RK4 of (7), inputs held */
    const double hh = 0.5 * dt, h6 = dt / 6.0;
    deriv(x, u, omega_r, f, p, k1);
    for (int j = 0; j < 12; j++) y[j] = x[j] + hh * k1[j];
    deriv(y, u, omega_r, f, p, k2);
    for (int j = 0; j < 12; j++) y[j] = x[j] + hh * k2[j];
    deriv(y, u, omega_r, f, p, k3);
    for (int j = 0; j < 12; j++) y[j] = x[j] + dt * k3[j];
    deriv(y, u, omega_r, f, p, k4);
    for (int j = 0; j < 12; j++) x[j] = x[j] + h6 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
    int was_landed = io[26] != 0.0, landed = 0;
    double touchdown = -1.0;
    if (p->ground != 0.0 && !(x[4] > 0.0)) {         /* ground at z = 0 */
        double vz = x[5];
        double lift = cos(x[6]) * cos(x[8]) * u[0] * p->inv_mass + f[2] * p->inv_mass - p->gravity;
        if (!was_landed && vz < 0.0) touchdown = -vz;
        if (lift > 0.0) {
            x[4] = 0.0;
            x[5] = py_max(vz, 0.0);
        } else {
            landed = 1;
            for (int j = 1; j < 10; j++) if (j != 2) x[j] = 0.0;
            x[11] = 0.0;
        }
    }
    if (landed) {
        io[32] = io[33] = io[34] = 0.0;
    } else {                                          /* (5): world acceleration under the realised u1 */
        double cphi = cos(x[6]), sphi = sin(x[6]), cth = cos(x[8]), sth = sin(x[8]);
        double cpsi = cos(x[10]), spsi = sin(x[10]), thrust = u[0] * p->inv_mass;
        io[32] = (cphi * sth * cpsi + sphi * spsi) * thrust + f[0] * p->inv_mass;
        io[33] = (cphi * sth * spsi - sphi * cpsi) * thrust + f[1] * p->inv_mass;
        io[34] = (cphi * cth) * thrust - p->gravity + f[2] * p->inv_mass;
    }
    io[22] = omega_r;
    io[26] = landed;
    io[28] = u[0]; io[29] = u[1]; io[30] = u[2]; io[31] = u[3];
    io[35] = touchdown;
}

/* The offboard attitude fast path (sitl/vehicle/vehicle.py Vehicle.step): the setpoint fit's reference
 * extrapolated to t_now exactly as flightcore/control/refderiv.py estimate() does it, then
 * vehicle_tick with it and no force, the state kept in io between calls.
 * fit (setpoint_fit.h has the whole layout): [0..2] angles, [3..5] rates, [6..8] accelerations of
 * the fit at its newest sample, [9] that sample's time (s), [10] u1 (N, clamped), [11] max
 * extrapolation (s), [12] max lookback (s), [61] t_now, [62] dt; the reference flown is left in [13..21].
 * Returns the touchdown speed (m/s) if the vehicle touched down, -2 if it is landed, else -1. */
double vehicle_fast_step(double *io, const VehicleParams *p, double *fit) {
    double t_now = fit[61], dt = fit[62];
    double tau = py_min(py_max(t_now - fit[9], -fit[12]), fit[11]);
    io[12] = fit[0] + fit[3] * tau + 0.5 * fit[6] * tau * tau;
    io[13] = fit[1] + fit[4] * tau + 0.5 * fit[7] * tau * tau;
    io[14] = wrap_pi(fit[2] + fit[5] * tau + 0.5 * fit[8] * tau * tau);
    io[15] = fit[3] + fit[6] * tau;
    io[16] = fit[4] + fit[7] * tau;
    io[17] = fit[5] + fit[8] * tau;
    io[18] = fit[6]; io[19] = fit[7]; io[20] = fit[8];
    for (int i = 0; i < 9; i++) fit[13 + i] = io[12 + i];
    io[21] = fit[10];
    io[23] = io[24] = io[25] = 0.0;
    io[27] = 1.0;
    vehicle_tick(io, p, dt);
    if (io[35] >= 0.0) return io[35];
    return io[26] != 0.0 ? -2.0 : -1.0;
}

/* A SET_ATTITUDE_TARGET's fields into the fit of a vehicle on the fast path (setpoint_fit.h):
 * 1 if taken (the window, the fit, u1 and the thrust updated), 0 for the Python path. */
int vehicle_fast_setpoint(double *fit, const double *sp) {
    return setpoint_into_fit(fit, sp);
}

/* The telemetry values of the state in io (telemetry_values.h): 1, or 0 for the Python path. */
int vehicle_telemetry(const double *io, const double *tp, double *out) {
    return telemetry_values(io, io + 32, tp, out);
}

/* The telemetry frames of the state in io (telemetry_frames.h): their length, or -1 for the Python path. */
int vehicle_telemetry_frames(const double *io, const double *tp, const WriteKind *kinds, int n, const double *spec,
                             uint8_t *out) {
    return telemetry_frames(io, io + 32, tp, kinds, n, spec, out);
}

/* The frames of kinds[0..n) (pointers) of the state in io and the fast path's fit, the stream
 * values included (stream_values.h, what a batch member's GCS streams carry): their length, or -1
 * for the Python path. What batch_telemetry.h sends, without the batch (tests/unit/sitl/test_telemetry_kernel.py). */
int vehicle_stream_frames(const double *io, const double *fit, const double *tp, const WriteKind *const *kinds,
                          int n, const double *spec, uint8_t *out) {
    double v[STREAM_VALUES];
    if (n > MEMBER_STREAMS || !telemetry_values(io, io + 32, tp, v)) return -1;
    v[VALUE_TIME_USEC] = spec[0];
    stream_values(io, fit, tp, v);
    return frames_of(v, kinds, n, (int)spec[1], (int)spec[2], (int)spec[3], out);
}

/* pyfloat.h's math.hypot, for its test against CPython's (tests/unit/sitl/test_telemetry_kernel.py) */
double vehicle_py_hypot(double x, double y) {
    return py_hypot(x, y);
}

/* Every fast-path vehicle of a sitl process stepped in one call (sitl/native/batch.py): for each
 * active slot, what Vehicle.step does on the fast path (sitl/vehicle/vehicle.py step, sitl/native/fast_path.py
 * _fast_step and Vehicle._battery), with the same double arithmetic:
 *   the offboard stream still fresh:  t - last_offboard_s <= timeout_s, else EV_STALE, not stepped
 *                                     (the Python step then runs the slow step, as Vehicle.step would)
 *   vehicle_fast_step at t; steps += 1
 *   battery_dt += dt; >= battery_period: the charge over battery_dt at the realised thrust
 *                                     (sitl/vehicle/sensors.py battery_step, armed), charged = 1, battery_dt = 0
 *   t += dt
 *   touched down or landed: EV_GROUND (touchdown: the speed, or -2), the slot leaves
 *   t >= next_due (the endpoint's earliest telemetry instant): EV_DUE; with streams of its links
 *   handed over (batch_telemetry.h), next_due is the instant anything else is due, and those
 *   streams are sent here when they alone are due (EV_DUE when they cannot be, or on a step that
 *   touched down)
 * A slot with any event is listed in events; returns how many. */
typedef struct {
    double *io;
    const VehicleParams *p;
    double *fit;
    double t, last_offboard_s, timeout_s, battery_dt, battery_period, next_due, touchdown;
    double consumed_mah, current_a, idle_current_a, hover_current_a, hover_thrust_n;   /* the battery */
    int64_t steps;
    int32_t active, event, charged, pad;
    MemberTelemetry telemetry, gcs, third;            /* the agent's, the GCS and the third link's (batch_telemetry.h) */
    /* vehicle_batch_read: read (set by Python for this call), what link_reader needs, and what it
     * took since Python's pull: datagrams, frames, the newest time_boot_ms, when (CLOCK_MONOTONIC) */
    int32_t read, read_ok, read_fd, read_sysid, read_port;
    uint32_t read_ip;
    int64_t fed_datagrams, fed_frames;
    double fed_last_ms, fed_heard_s;
    int64_t read_ns;                                  /* batch_loop.h's reads' time, for Python's costs */
} FastSlot;

typedef struct {
    int32_t n, pad;
    double dt;
} BatchControl;

enum { EV_STALE = 1, EV_GROUND = 2, EV_DUE = 8 };

/* sitl/vehicle/sensors.py battery_step for an armed vehicle: current ~ (thrust / hover)^1.5 x hover current */
static void battery_charge(FastSlot *s, double thrust_n, double dt) {
    double current = thrust_n > 0.0 ? s->idle_current_a + s->hover_current_a * pow(thrust_n / s->hover_thrust_n, 1.5)
                                    : s->idle_current_a;
    s->consumed_mah = s->consumed_mah + current * dt / 3.6;
    s->current_a = current;
    s->charged = 1;
}

int vehicle_fast_batch(FastSlot *slots, const BatchControl *ctl, int32_t *events) {
    const double dt = ctl->dt;
    int k = 0;
    for (int i = 0; i < ctl->n; i++) {
        FastSlot *s = slots + i;
        if (!s->active) continue;
        int ev = 0;
        if (!(s->t - s->last_offboard_s <= s->timeout_s)) {
            s->active = 0;
            s->event = EV_STALE;
            events[k++] = i;
            continue;
        }
        s->fit[61] = s->t;
        s->fit[62] = dt;
        double r = vehicle_fast_step(s->io, s->p, s->fit);
        s->steps += 1;
        s->battery_dt += dt;
        if (s->battery_dt >= s->battery_period) {      /* Vehicle._battery, at this step's realised u1 */
            battery_charge(s, s->io[28], s->battery_dt);
            s->battery_dt = 0.0;
        }
        s->t += dt;
        if (r != -1.0) {
            s->touchdown = r;
            s->active = 0;
            ev |= EV_GROUND;
        }
        MemberTelemetry *api = &s->telemetry, *gcs = &s->gcs, *third = &s->third;
        int api_due = api->on && s->t >= api->next, gcs_due = gcs->on && s->t >= gcs->next;
        int third_due = third->on && s->t >= third->next;
        if (s->t >= s->next_due || ((api_due || gcs_due || third_due) && (ev & EV_GROUND))) {
            ev |= EV_DUE;                                   /* Python sends all that is due */
        } else if (api_due || gcs_due || third_due) {
            double v[STREAM_VALUES];
            int done = 0;                                   /* the values, once for every link */
            if (api_due && !member_telemetry(api, s->io, s->fit, s->t, v, &done)) ev |= EV_DUE;
            if (gcs_due && !member_telemetry(gcs, s->io, s->fit, s->t, v, &done)) ev |= EV_DUE;
            if (third_due && !member_telemetry(third, s->io, s->fit, s->t, v, &done)) ev |= EV_DUE;
        }
        s->event = ev;
        if (ev) events[k++] = i;
    }
    return k;
}

/* The API links of the slots Python marked (read = 1), from slot `from` on, read as
 * sitl/native/link_reader.py LinkReader.read reads one (link_read.h): the setpoints from the partner into
 * the slot's fit at its time, the offboard instant refreshed, the counts kept for Python's pull.
 * Returns the first slot whose link has datagrams for Python (in c's buffers, rest_from on: Python
 * handles them, then calls again from the next slot), or -1 when every marked link is read. */
int vehicle_batch_read(FastSlot *slots, const BatchControl *ctl, int32_t from, LinkRead *c, const ReadKind *kind) {
    for (int i = from; i < ctl->n; i++) {
        FastSlot *s = slots + i;
        if (!s->read) continue;
        s->read = 0;
        c->fd = s->read_fd; c->sysid = s->read_sysid; c->take = 1;
        c->partner_ip = s->read_ip; c->partner_port = s->read_port; c->t_now = s->t;
        if (link_read_into(c, kind, s->fit) < 0) continue;       /* fast_link.py: nothing, as UdpLink.poll */
        if (c->taken_frames) {                                    /* Vehicle.took_setpoints, link.heard_partner */
            struct timespec now;
            clock_gettime(CLOCK_MONOTONIC, &now);
            s->fed_datagrams += c->taken_datagrams;
            s->fed_frames += c->taken_frames;
            if (c->last_ms > s->fed_last_ms) s->fed_last_ms = c->last_ms;
            s->fed_heard_s = (double)now.tv_sec + 1e-9 * (double)now.tv_nsec;
            s->last_offboard_s = s->t;
        }
        if (c->rest_from < c->datagrams) return i;
    }
    return -1;
}

/* The process loop in C while nothing needs Python (sitl/loop/realtime.py): after the two calls it runs. */
#include "batch_loop.h"
