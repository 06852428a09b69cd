/* The formation laws of a sweep's C engine (fleet/sim/native/formation_kernel.c): the error channels,
 * STT (flightcore/laws/stt.py), SAA and its paper form (saa.py, saa_paper.py), PID (pid.py) and
 * STT-DOB (stt_dob.py), each the scalar Python path's expressions in its order, with Python's
 * min/max (pyfloat.h). Point holds one sweep point's numbers. */
#ifndef STT_FORMATION_LAWS_H
#define STT_FORMATION_LAWS_H
#include <math.h>

#include "pyfloat.h"      /* flightlink/native/ */

#define DEG 0.017453292519943295

enum { LAW_STT = 0, LAW_SAA = 1, LAW_SAA_PAPER = 2, LAW_PID = 3, LAW_STT_DOB = 4 };

typedef struct {
    /* flightcore/dynamics/model.py Coefficients */
    double mass, inv_mass, gravity, roll_coupling, pitch_coupling, yaw_coupling, roll_gyro, pitch_gyro;
    double inv_ixx, inv_iyy, inv_izz, ixx, iyy, izz;
    /* flightcore/gains.py BacksteppingGains, PidGains; flightcore/vehicle_params.py AttitudeGains */
    double k1, k2, k3, k4, min_collective, max_tilt_deg;
    double k7, k8, k9, k10, k11, k12;
    double kp, ki, kd, integral_limit;
    /* flightcore/laws/stt_dob.py DobGains */
    double dob_bandwidth, dob_max_accel, dob_tau;
    /* the AscendingCircle: omega signed, centre (cx, cy), start height z0 */
    double radius, omega, cx, cy, z0, climb;
    double yaw, start_x, start_y, start_z;
    double pulse_end;     /* the last pulse's end (s), NaN without one */
} Point;

/* per vehicle: what its law keeps from step to step (PidState, DobState) */
typedef struct {
    double integral[3];
    double d_hat[3], d1_hat[3], d2_hat[3], u1, u1_acting;
    int has_u1, has_acting;
} LawState;

typedef struct { double e1, e2, acc, acc_dot, acc_ddot; } Channel;

/* cos and sin of a state's roll, pitch and yaw: one set per step serves the metrics, the law, the
 * observer and RK4's first stage (libm's values, computed once instead of five times) */
typedef struct { double cphi, sphi, cth, sth, cpsi, spsi; } Trig;

static void trig_of(const double *x, Trig *t) {
    t->cphi = cos(x[6]); t->sphi = sin(x[6]); t->cth = cos(x[8]); t->sth = sin(x[8]);
    t->cpsi = cos(x[10]); t->spsi = sin(x[10]);
}

typedef struct {
    double u1, ang[3], rate[3], accel[3];
    double jerk_cmd[3], snap_cmd[3];
} Cmd;

/* stt.backstepping_channel: (11)-(14) for z, (26)-(29) for x, y */
static Channel channel(const double *l, const double *d, double pos, double vel, double acc, double k_a,
                       double k_b) {
    Channel c;
    double e1 = (l[0] - pos) - d[0];
    double e1_dot = (l[1] - vel) - d[1];
    double vbar = -k_a * e1 + d[1];
    double e2 = (l[1] - vel) - vbar;
    double vbar_dot = -k_a * e1_dot + d[2];
    double a = l[2] + k_b * e2 - vbar_dot + e1;
    double e1_ddot = (l[2] - acc) - d[2];
    double a_dot = l[3] + k_b * (e1_ddot + k_a * e1_dot) - (-k_a * e1_ddot + d[3]) + e1_dot;
    double e1_dddot = (l[3] - a_dot) - d[3];
    double a_ddot = l[4] + k_b * (e1_dddot + k_a * e1_ddot) - (-k_a * e1_dddot + d[4]) + e1_ddot;
    c.e1 = e1; c.e2 = e2; c.acc = a; c.acc_dot = a_dot; c.acc_ddot = a_ddot;
    return c;
}

/* pid.pid_channel */
static Channel pid_channel(const double *l, const double *d, double pos, double vel, double acc, double integral,
                           const Point *p) {
    Channel c;
    double e = (l[0] - pos) - d[0];
    double e_dot = (l[1] - vel) - d[1];
    double e_ddot = (l[2] - acc) - d[2];
    double a = (l[2] - d[2]) + p->kp * e + p->ki * integral + p->kd * e_dot;
    double a_dot = (l[3] - d[3]) + p->kp * e_dot + p->ki * e + p->kd * e_ddot;
    double e_dddot = (l[3] - a_dot) - d[3];
    double a_ddot = (l[4] - d[4]) + p->kp * e_ddot + p->ki * e_dot + p->kd * e_dddot;
    c.e1 = e; c.e2 = e_dot; c.acc = a; c.acc_dot = a_dot; c.acc_ddot = a_ddot;
    return c;
}

/* stt.transformed_inputs (29): u_p = T2^-1 (a_x, a_y), with derivatives; w1 = u_pitch, w2 = u_roll */
static void transformed(const Channel *cx, const Channel *cy, double s_val, double s_dot, double s_ddot,
                        const Trig *tr, double yaw_rate, double yaw_accel, double *w1, double *w2) {
    double cpsi = tr->cpsi, spsi = tr->spsi;
    double n1 = cpsi * cx->acc + spsi * cy->acc, n2 = spsi * cx->acc - cpsi * cy->acc;
    double m1 = cpsi * cx->acc_dot + spsi * cy->acc_dot, m2 = spsi * cx->acc_dot - cpsi * cy->acc_dot;
    double q1 = cpsi * cx->acc_ddot + spsi * cy->acc_ddot, q2 = spsi * cx->acc_ddot - cpsi * cy->acc_ddot;
    double n1_dot = m1 - yaw_rate * n2, n2_dot = m2 + yaw_rate * n1;
    double n1_ddot = q1 - yaw_rate * m2 - yaw_accel * n2 - yaw_rate * n2_dot;
    double n2_ddot = q2 + yaw_rate * m1 + yaw_accel * n1 + yaw_rate * n1_dot;
    double inv_s = 1.0 / s_val;
    w1[0] = n1 * inv_s; w2[0] = n2 * inv_s;
    w1[1] = (n1_dot - w1[0] * s_dot) * inv_s; w2[1] = (n2_dot - w2[0] * s_dot) * inv_s;
    w1[2] = (n1_ddot - 2.0 * w1[1] * s_dot - w1[0] * s_ddot) * inv_s;
    w2[2] = (n2_ddot - 2.0 * w2[1] * s_dot - w2[0] * s_ddot) * inv_s;
}

/* stt._atan_with_derivatives */
static void atan_chain(double v, double v_dot, double v_ddot, double *o) {
    double den = 1.0 + v * v;
    o[0] = atan(v);
    o[1] = v_dot / den;
    o[2] = v_ddot / den - 2.0 * v * v_dot * v_dot / (den * den);
}

/* stt.reference_angles (34), (35) */
static void reference_angles(const double *u_pitch, const double *w2, double *phi, double *th) {
    atan_chain(u_pitch[0], u_pitch[1], u_pitch[2], th);
    double cth = cos(th[0]), sth = sin(th[0]);
    double q = w2[0] * cth;
    double q_dot = w2[1] * cth - w2[0] * sth * th[1];
    double q_ddot = w2[2] * cth - 2.0 * w2[1] * sth * th[1] - w2[0] * (cth * th[1] * th[1] + sth * th[2]);
    atan_chain(q, q_dot, q_ddot, phi);
}

/* stt.thrust (15) with the actual roll and pitch limited to max_tilt_deg */
static double stt_thrust(double s_val, const double *x, const Trig *tr, const Point *p) {
    double lim = p->max_tilt_deg * DEG;
    double phi = py_min(py_max(x[6], -lim), lim);
    double theta = py_min(py_max(x[8], -lim), lim);
    double t1 = (phi == x[6] ? tr->cphi : cos(phi)) * (theta == x[8] ? tr->cth : cos(theta)) * p->inv_mass;
    return s_val / t1;
}

/* stt_dob.observe: the observer over dt from this step's measured acceleration */
static void observe(LawState *s, const Trig *tr, const double *acc, double dt, const Point *p) {
    if (!s->has_u1) return;
    double acting = s->has_acting ? s->u1_acting : s->u1;
    double keep = exp(-dt / py_max(p->dob_tau, 1e-300));
    acting = s->u1 + (acting - s->u1) * keep;
    double cphi = tr->cphi, sphi = tr->sphi, cth = tr->cth, sth = tr->sth, cpsi = tr->cpsi, spsi = tr->spsi;
    double f_t[3] = {(cphi * sth * cpsi + sphi * spsi) * acting, (cphi * sth * spsi - sphi * cpsi) * acting,
                     (cphi * cth) * acting};
    double gravity[3] = {0.0, 0.0, p->mass * p->gravity};
    double w = p->dob_bandwidth, limit = p->mass * p->dob_max_accel;
    for (int a = 0; a < 3; a++) {
        double raw = p->mass * acc[a] - f_t[a] + gravity[a];
        double r = raw - s->d_hat[a];
        double d = s->d_hat[a] + dt * (s->d1_hat[a] + 3.0 * w * r);
        double inside = fabs(d) < limit ? 1.0 : 0.0;
        double d1 = (s->d1_hat[a] + dt * (s->d2_hat[a] + 3.0 * w * w * r)) * inside;
        double d2 = (s->d2_hat[a] + dt * (w * w * w * r)) * inside;
        s->d_hat[a] = py_min(py_max(d, -limit), limit);
        s->d1_hat[a] = d1;
        s->d2_hat[a] = d2;
    }
    s->u1_acting = acting;
    s->has_acting = 1;
}

/* One vehicle's command: the law `law` on the leader's Flat l[axis][0..4] and the offset d[axis][0..4]. */
static void command(int law, LawState *s, double l[3][5], double d[3][5], const double *x, const Trig *tr,
                    const double *acc, const double *yaw_ref, double dt, const Point *p, Cmd *out) {
    Channel ch[3], used[3];
    if (law == LAW_STT_DOB) observe(s, tr, acc, dt, p);
    for (int a = 0; a < 3; a++) {
        if (law == LAW_PID) {
            ch[a] = pid_channel(l[a], d[a], x[2 * a], x[2 * a + 1], acc[a], s->integral[a], p);
        } else {
            double k_a = a < 2 ? p->k3 : p->k1, k_b = a < 2 ? p->k4 : p->k2;
            ch[a] = channel(l[a], d[a], x[2 * a], x[2 * a + 1], acc[a], k_a, k_b);
        }
        used[a] = ch[a];
        if (law == LAW_STT_DOB) {                                   /* (DOB-a) */
            used[a].acc = ch[a].acc - s->d_hat[a] * p->inv_mass;
            used[a].acc_dot = ch[a].acc_dot - s->d1_hat[a] * p->inv_mass;
            used[a].acc_ddot = ch[a].acc_ddot - s->d2_hat[a] * p->inv_mass;
        }
    }
    if (law == LAW_PID) {
        double lim = p->integral_limit;
        for (int a = 0; a < 3; a++) s->integral[a] = py_min(py_max(s->integral[a] + ch[a].e1 * dt, -lim), lim);
    }
    double s_val, s_dot, s_ddot;
    if (law == LAW_SAA_PAPER) {                                     /* the hover-linearised divisor g */
        s_val = p->gravity; s_dot = 0.0; s_ddot = 0.0;
    } else {                                                        /* collective (19), guarded */
        s_val = used[2].acc + p->gravity; s_dot = used[2].acc_dot; s_ddot = used[2].acc_ddot;
        if (s_val < p->min_collective) { s_val = p->min_collective; s_dot = 0.0; s_ddot = 0.0; }
    }
    double w1[3], w2[3], phi[3], th[3];
    transformed(&used[0], &used[1], s_val, s_dot, s_ddot, tr, x[11], yaw_ref[2], w1, w2);   /* (29) */
    if (law == LAW_STT || law == LAW_STT_DOB) {
        reference_angles(w1, w2, phi, th);                          /* (34), (35) */
        out->u1 = stt_thrust(s_val, x, tr, p);                 /* (15) */
    } else {                                                        /* the small-angle forms: angles = u_p */
        for (int j = 0; j < 3; j++) { th[j] = w1[j]; phi[j] = w2[j]; }
        out->u1 = law == LAW_SAA_PAPER ? p->mass * (p->gravity + used[2].acc) : p->mass * s_val;
    }
    if (law == LAW_STT_DOB) { s->u1 = out->u1; s->has_u1 = 1; }
    for (int j = 0; j < 3; j++) {
        out->ang[j] = j == 0 ? phi[0] : j == 1 ? th[0] : yaw_ref[0];
        out->rate[j] = j == 0 ? phi[1] : j == 1 ? th[1] : yaw_ref[1];
        out->accel[j] = j == 0 ? phi[2] : j == 1 ? th[2] : yaw_ref[2];
        out->jerk_cmd[j] = ch[j].acc_dot;                           /* make_command: the law's own channels */
        out->snap_cmd[j] = ch[j].acc_ddot;
    }
}

#endif
