/* The batch closed loop of fleet/sim/batch.py in C, for `fleet bench batch`: N independent vehicles,
 * each flying the STT law (flightcore/laws/stt.py, eqs (8)-(35) with the attitude feed-forward) to its
 * slot on an ascending circle, the backstepping attitude law (flightcore/control/attitude.py, (36)-(44)), and
 * RK4 of the model (flightcore/dynamics/model.py, eq (5)/(7)) with the paper's ideal inputs.
 *
 * It mirrors the Python reference line for line (same expressions, same order) and is built with
 * strict IEEE arithmetic, so it reproduces the scalar engine bit for bit; the tests check it.
 * State is structure-of-arrays, chi[k * n + i].
 */
#include <math.h>

#include "pyfloat.h"      /* flightlink/native/ */
#include "batch_params.h"

/* one backstepping channel: (11)-(14) / (26)-(29) and the derivatives of the commanded acceleration */
static inline void channel(double l0, double l1, double l2, double l3, double l4, double d0,
                           double pos, double vel, double acc, double ka, double kb,
                           double *a_out, double *adot_out, double *addot_out) {
    const double d1 = 0.0, d2 = 0.0, d3 = 0.0, d4 = 0.0;
    double e1 = (l0 - pos) - d0;
    double e1_dot = (l1 - vel) - d1;
    double vbar = -ka * e1 + d1;
    double e2 = (l1 - vel) - vbar;
    double vbar_dot = -ka * e1_dot + d2;
    double a = l2 + kb * e2 - vbar_dot + e1;
    double e1_ddot = (l2 - acc) - d2;
    double a_dot = l3 + kb * (e1_ddot + ka * e1_dot) - (-ka * e1_ddot + d3) + e1_dot;
    double e1_dddot = (l3 - a_dot) - d3;
    double a_ddot = l4 + kb * (e1_dddot + ka * e1_ddot) - (-ka * e1_dddot + d4) + e1_ddot;
    *a_out = a; *adot_out = a_dot; *addot_out = a_ddot;
}

static inline void deriv(const double *x, double u1, double u2, double u3, double u4, const Params *p, double *k) {
    double phi = x[6], phid = x[7], th = x[8], thd = x[9], psi = x[10], psid = x[11];
    double cphi = cos(phi), sphi = sin(phi), cth = cos(th), sth = sin(th), cpsi = cos(psi), spsi = sin(psi);
    double thrust = u1 * p->inv_mass;
    k[0] = x[1];
    k[1] = (cphi * sth * cpsi + sphi * spsi) * thrust + 0.0 * p->inv_mass;
    k[2] = x[3];
    k[3] = (cphi * sth * spsi - sphi * cpsi) * thrust + 0.0 * p->inv_mass;
    k[4] = x[5];
    k[5] = (cphi * cth) * thrust - p->gravity + 0.0 * p->inv_mass;
    k[6] = phid;
    k[7] = thd * psid * p->roll_coupling - p->roll_gyro * thd * 0.0 + u2 * p->inv_ixx;
    k[8] = thd;
    k[9] = psid * phid * p->pitch_coupling + p->pitch_gyro * phid * 0.0 + u3 * p->inv_iyy;
    k[10] = psid;
    k[11] = thd * phid * p->yaw_coupling + u4 * p->inv_izz;
}

static inline void atan_chain(double v, double v_dot, double v_ddot, double *o, double *o_dot, double *o_ddot) {
    double den = 1.0 + v * v;
    *o = atan(v);
    *o_dot = v_dot / den;
    *o_ddot = v_ddot / den - 2.0 * v * v_dot * v_dot / (den * den);
}

static inline double clamp(double v, double lim) { return fmin(fmax(v, -lim), lim); }

/* `steps` steps of dt from time t0 for n vehicles; slot i = circle + grid[(0..2) * n + i] */
void closed_loop(int n, int steps, double dt, double t0, double *chi, double *acc, const double *grid,
                 const Params *p) {
    const double hh = 0.5 * dt, h6 = dt / 6.0, r = p->radius, w = p->omega;
    const double w2 = w * w, w3 = w2 * w, w4 = w2 * w2;
    for (int s = 0; s < steps; s++) {
        double t = t0 + s * dt;
        double ang = 0.5 * PI + w * t, ca = cos(ang), sa = sin(ang);
        double L[3][5] = {
            {p->cx + r * ca, -r * w * sa, -r * w2 * ca, r * w3 * sa, r * w4 * ca},
            {p->cy + r * sa, r * w * ca, -r * w2 * sa, -r * w3 * ca, r * w4 * sa},
            {p->z0 + p->climb * t, p->climb, 0.0, 0.0, 0.0}};
        for (int i = 0; i < n; i++) {
            double x[12], k1[12], k2[12], k3[12], k4[12], y[12];
            for (int j = 0; j < 12; j++) x[j] = chi[j * n + i];
            /* -- STT law (8)-(35); d_i = -grid_i -- */
            double ax, axd, axdd, ay, ayd, aydd, az, azd, azdd;
            channel(L[0][0], L[0][1], L[0][2], L[0][3], L[0][4], -grid[i], x[0], x[1], acc[i], p->k3, p->k4, &ax, &axd, &axdd);
            channel(L[1][0], L[1][1], L[1][2], L[1][3], L[1][4], -grid[n + i], x[2], x[3], acc[n + i], p->k3, p->k4, &ay, &ayd, &aydd);
            channel(L[2][0], L[2][1], L[2][2], L[2][3], L[2][4], -grid[2 * n + i], x[4], x[5], acc[2 * n + i], p->k1, p->k2, &az, &azd, &azdd);
            double s_val = az + p->gravity, s_dot = azd, s_ddot = azdd;         /* (19), guarded */
            if (s_val < p->min_collective) { s_val = p->min_collective; s_dot = 0.0; s_ddot = 0.0; }
            double yaw = x[10], yaw_rate = x[11], yaw_accel = 0.0;
            double cpsi = cos(yaw), spsi = sin(yaw);
            double n1 = cpsi * ax + spsi * ay, n2 = spsi * ax - cpsi * ay;     /* (29) */
            double m1 = cpsi * axd + spsi * ayd, m2 = spsi * axd - cpsi * ayd;
            double q1 = cpsi * axdd + spsi * aydd, q2 = spsi * axdd - cpsi * aydd;
            double n1_dot = m1 - yaw_rate * n2, n2_dot = m2 + yaw_rate * n1;
            double n1_ddot = q1 - yaw_rate * m2 - yaw_accel * n2 - yaw_rate * n2_dot;
            double n2_ddot = q2 + yaw_rate * m1 + yaw_accel * n1 + yaw_rate * n1_dot;
            double inv_s = 1.0 / s_val;
            double w1 = n1 * inv_s, wr = n2 * inv_s;
            double w1_dot = (n1_dot - w1 * s_dot) * inv_s, wr_dot = (n2_dot - wr * s_dot) * inv_s;
            double w1_ddot = (n1_ddot - 2.0 * w1_dot * s_dot - w1 * s_ddot) * inv_s;
            double wr_ddot = (n2_ddot - 2.0 * wr_dot * s_dot - wr * s_ddot) * inv_s;
            double th_d, th_dot, th_ddot, ph_d, ph_dot, ph_ddot;               /* (34), (35) */
            atan_chain(w1, w1_dot, w1_ddot, &th_d, &th_dot, &th_ddot);
            double cth = cos(th_d), sth = sin(th_d);
            double q = wr * cth;
            double q_dot = wr_dot * cth - wr * sth * th_dot;
            double q_ddot = wr_ddot * cth - 2.0 * wr_dot * sth * th_dot - wr * (cth * th_dot * th_dot + sth * th_ddot);
            atan_chain(q, q_dot, q_ddot, &ph_d, &ph_dot, &ph_ddot);
            double t1 = cos(clamp(x[6], p->max_tilt_rad)) * cos(clamp(x[8], p->max_tilt_rad)) * p->inv_mass;
            double u1 = s_val / t1;                                            /* (15) */
            /* -- attitude (36)-(44), Omega_r = 0 -- */
            double f1 = x[9] * x[11] * p->roll_coupling - p->roll_gyro * x[9] * 0.0;
            double f2 = x[11] * x[7] * p->pitch_coupling + p->pitch_gyro * x[7] * 0.0;
            double f3 = x[9] * x[7] * p->yaw_coupling;
            double e1 = wrap_pi(x[6] - ph_d), e2 = x[7] - (-p->k7 * e1 + ph_dot);
            double vdot = -p->k7 * (x[7] - ph_dot) + ph_ddot;
            double u2 = p->ixx * (-p->k8 * e2 - f1 + vdot - e1);
            e1 = wrap_pi(x[8] - th_d); e2 = x[9] - (-p->k9 * e1 + th_dot);
            vdot = -p->k9 * (x[9] - th_dot) + th_ddot;
            double u3 = p->iyy * (-p->k10 * e2 - f2 + vdot - e1);
            e1 = wrap_pi(x[10] - 0.0); e2 = x[11] - (-p->k11 * e1 + 0.0);
            vdot = -p->k11 * (x[11] - 0.0) + 0.0;
            double u4 = p->izz * (-p->k12 * e2 - f3 + vdot - e1);
            /* -- RK4 of (7) -- */
            deriv(x, u1, u2, u3, u4, p, k1);
            for (int j = 0; j < 12; j++) y[j] = x[j] + hh * k1[j];
            deriv(y, u1, u2, u3, u4, p, k2);
            for (int j = 0; j < 12; j++) y[j] = x[j] + hh * k2[j];
            deriv(y, u1, u2, u3, u4, p, k3);
            for (int j = 0; j < 12; j++) y[j] = x[j] + dt * k3[j];
            deriv(y, u1, u2, u3, u4, p, k4);
            for (int j = 0; j < 12; j++) {
                x[j] = x[j] + h6 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
                chi[j * n + i] = x[j];
            }
            double cphi = cos(x[6]), sphi = sin(x[6]), cth2 = cos(x[8]), sth2 = sin(x[8]);
            double cps = cos(x[10]), sps = sin(x[10]), thrust = u1 * p->inv_mass;
            acc[i] = (cphi * sth2 * cps + sphi * sps) * thrust + 0.0 * p->inv_mass;
            acc[n + i] = (cphi * sth2 * sps - sphi * cps) * thrust + 0.0 * p->inv_mass;
            acc[2 * n + i] = (cphi * cth2) * thrust - p->gravity + 0.0 * p->inv_mass;
        }
    }
}
