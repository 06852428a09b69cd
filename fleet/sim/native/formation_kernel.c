/* A sweep task's formations in C: `simulate` (fleet/sim/simulate.py) for points that
 * fleet/sim/formation_batch.py `unbatchable` lets through (ideal inputs, no ground, an ascending
 * circle), each point a leader and its followers, one point after another.
 *
 * Per step, as simulate does it: the leader flies STT (STT-DOB when the followers do,
 * flightcore/laws/registry.py leader_law_name) on the circle with d = 0; each follower flies the
 * law under test on what it sees of the leader (its position, velocity and measured acceleration,
 * the jerk and snap its law commanded: Assumption 1); then every vehicle's attitude law (36)-(44)
 * and RK4 of (7) with the disturbance pulses. The metrics are fly_batch's, accumulated as it flies.
 *
 * Every expression is the scalar Python path's, in its order (flightcore/laws/*.py,
 * flightcore/control/attitude.py, flightcore/dynamics/model.py and rk4.py), with Python's min/max
 * (pyfloat.h) and strict IEEE arithmetic (flightlink/native/build.py), so the states are simulate's
 * bit for bit; tests/unit/fleet/test_formation_kernel.py holds it to `fleet sim --json` point by point.
 */
#include <math.h>
#include <stdlib.h>

#include "pyfloat.h"      /* flightlink/native/ */
#include "formation_laws.h"

#define DIVERGENCE_RADIUS_M 1000.0     /* fleet/sim/simulate.py */
#define TURNED_OVER_RAD PI
#define LOST_BOUND 1e6
#define MAX_VEHICLES 64

/* attitude.attitude_control (40)-(41), Omega_r = 0 (ideal inputs) */
static void attitude(const double *x, const Cmd *c, int feedforward, const Point *p, double *u) {
    const double omega_r = 0.0;
    double f1 = x[9] * x[11] * p->roll_coupling - p->roll_gyro * x[9] * omega_r;
    double f2 = x[11] * x[7] * p->pitch_coupling + p->pitch_gyro * x[7] * omega_r;
    double f3 = x[9] * x[7] * p->yaw_coupling;
    const double kk[3][2] = {{p->k7, p->k8}, {p->k9, p->k10}, {p->k11, p->k12}};
    const double inertia[3] = {p->ixx, p->iyy, p->izz}, f[3] = {f1, f2, f3};
    for (int j = 0; j < 3; j++) {
        double rate = feedforward ? c->rate[j] : 0.0, accel = feedforward ? c->accel[j] : 0.0;
        double e1 = wrap_pi(x[6 + 2 * j] - c->ang[j]);
        double virtual_rate = -kk[j][0] * e1 + rate;
        double e2 = x[7 + 2 * j] - virtual_rate;
        double vdot = -kk[j][0] * (x[7 + 2 * j] - rate) + accel;
        u[1 + j] = inertia[j] * (-kk[j][1] * e2 - f[j] + vdot - e1);
    }
}

/* model.translational_acceleration at the attitude whose cos and sin are `t` */
static void translational(const Trig *t, double u1, const double *force, const Point *p, double *out) {
    double thrust = u1 * p->inv_mass;
    out[0] = (t->cphi * t->sth * t->cpsi + t->sphi * t->spsi) * thrust + force[0] * p->inv_mass;
    out[1] = (t->cphi * t->sth * t->spsi - t->sphi * t->cpsi) * thrust + force[1] * p->inv_mass;
    out[2] = (t->cphi * t->cth) * thrust - p->gravity + force[2] * p->inv_mass;
}

/* model.derivative (7), Omega_r = 0 */
static void derivative(const double *x, const Trig *t, const double *u, const double *force, const Point *p,
                       double *k) {
    const double omega_r = 0.0;
    double a[3];
    translational(t, u[0], force, p, a);
    k[0] = x[1]; k[1] = a[0]; k[2] = x[3]; k[3] = a[1]; k[4] = x[5]; k[5] = a[2];
    k[6] = x[7];
    k[7] = x[9] * x[11] * p->roll_coupling - p->roll_gyro * x[9] * omega_r + u[1] * p->inv_ixx;
    k[8] = x[9];
    k[9] = x[11] * x[7] * p->pitch_coupling + p->pitch_gyro * x[7] * omega_r + u[2] * p->inv_iyy;
    k[10] = x[11];
    k[11] = x[9] * x[7] * p->yaw_coupling + u[3] * p->inv_izz;
}

/* rk4.rk4_step from x, whose cos and sin are tr; leaves tr those of the new state */
static void rk4(double *x, Trig *tr, double h, const double *u, const double *force, const Point *p) {
    double hh = 0.5 * h, k1[12], k2[12], k3[12], k4[12], y[12];
    Trig ty;
    derivative(x, tr, u, force, p, k1);
    for (int j = 0; j < 12; j++) y[j] = x[j] + hh * k1[j];
    trig_of(y, &ty);
    derivative(y, &ty, u, force, p, k2);
    for (int j = 0; j < 12; j++) y[j] = x[j] + hh * k2[j];
    trig_of(y, &ty);
    derivative(y, &ty, u, force, p, k3);
    for (int j = 0; j < 12; j++) y[j] = x[j] + h * k3[j];
    trig_of(y, &ty);
    derivative(y, &ty, u, force, p, k4);
    double h6 = h / 6.0;
    for (int j = 0; j < 12; j++) x[j] = x[j] + h6 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
    trig_of(x, tr);
}

/* simulate.divergence: 0 none, else 1 + the index of DIVERGENCE_REASONS */
static int divergence(const double *x) {
    for (int j = 0; j < 12; j++) if (!isfinite(x[j])) return 1;
    if (fabs(x[6]) > TURNED_OVER_RAD || fabs(x[8]) > TURNED_OVER_RAD) return 2;
    if (sqrt(x[0] * x[0] + x[2] * x[2] + x[4] * x[4]) > DIVERGENCE_RADIUS_M) return 3;
    return 0;
}

static int lost(const double *x) {
    for (int j = 0; j < 12; j++) if (!(isfinite(x[j]) && fabs(x[j]) < LOST_BOUND)) return 1;
    return 0;
}

/* numpy's minimum / maximum (fly_batch's metrics): NaN wins */
static inline double np_min(double a, double b) { return (a != a || b != b) ? NAN : (b < a ? b : a); }
static inline double np_max(double a, double b) { return (a != a || b != b) ? NAN : (b > a ? b : a); }

#define OUT_FIXED 6
#define OUT_PER_FOLLOWER 4

/* One run of `simulate` per law and point, the laws of a point sharing its leader (their leader law
 * is the same: the caller groups them), for `steps` steps of dt. Vehicle 0 is the leader, vehicle
 * 1 + l * n_f + f follower f of law l; a law's run ends, as simulate's does, when one of its
 * vehicles is lost after diverging, and the point's when every run has.
 * offsets: (n_p, n_f, 3) the world d_i; pulses: (n_p, n_pulses, 5) at, until, force (N, ENU);
 * targets: (n_pulses, 1 + n_f) 1 where the pulse pushes that vehicle of a run.
 * out (n_p, n_laws, OUT_FIXED + OUT_PER_FOLLOWER n_f): min cos tilt, diverged_at (NaN), diverged
 * vehicle of the run (-1), reason (0..2, -1), last_k, count; per follower: the sum of err^2 over
 * the final window, its max, the last step >= the pulse end with err >= threshold (-1), the last
 * sample's err. Returns 0, or -1 when the vehicles do not fit. */
int fly_points(int n_p, int n_f, int n_pulses, int steps, double dt, int n_laws, const int *laws, int feedforward,
               double final_window_s, double threshold, const Point *points, const double *offsets,
               const double *pulses, const int *targets, double *out) {
    int n_v = 1 + n_laws * n_f, n_run = 1 + n_f, lead_law = LAW_STT, stride = OUT_FIXED + OUT_PER_FOLLOWER * n_f;
    if (n_v > MAX_VEHICLES || n_f < 1 || n_laws < 1) return -1;
    for (int l = 0; l < n_laws; l++) if (laws[l] == LAW_STT_DOB) lead_law = LAW_STT_DOB;
    if (lead_law == LAW_STT_DOB && n_laws != 1) return -1;
    double t_end = steps * dt;
    for (int ip = 0; ip < n_p; ip++) {
        const Point *p = &points[ip];
        const double *offs = offsets + (size_t)ip * n_f * 3, *pl = pulses + (size_t)ip * n_pulses * 5;
        double x[MAX_VEHICLES][12], acc[MAX_VEHICLES][3], err[MAX_VEHICLES];
        Trig tr[MAX_VEHICLES];
        LawState ls[MAX_VEHICLES] = {{{0.0}}};
        Cmd cmd[MAX_VEHICLES];
        int active[MAX_VEHICLES], count[MAX_VEHICLES], n_active = n_laws;
        for (int v = 0; v < n_v; v++) {                             /* simulate.initial_state */
            double init[12] = {p->start_x, 0.0, p->start_y, 0.0, p->start_z, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
            for (int j = 0; j < 12; j++) x[v][j] = init[j];
            acc[v][0] = acc[v][1] = acc[v][2] = 0.0;
            trig_of(x[v], &tr[v]);
        }
        for (int l = 0; l < n_laws; l++) {
            double *o = out + ((size_t)ip * n_laws + l) * stride;
            o[0] = 1.0; o[1] = NAN; o[2] = -1.0; o[3] = -1.0; o[4] = steps;
            for (int f = 0; f < n_f; f++) {
                double *fo = o + OUT_FIXED + OUT_PER_FOLLOWER * f;
                fo[0] = 0.0; fo[1] = 0.0; fo[2] = -1.0; fo[3] = 0.0;
            }
            active[l] = 1; count[l] = 0;
        }
        const double yaw_ref[3] = {p->yaw, 0.0, 0.0};
        const double lead_yaw[3] = {p->yaw + 0.0, 0.0, 0.0};     /* Scenario.leader_yaw, no yaw rate */
        const double r = p->radius, w = p->omega, w2 = w * w, w3 = w2 * w, w4 = w2 * w2;
        for (int k = 0; k <= steps; k++) {
            double t = k * dt;
            int in_window = t >= t_end - final_window_s + 1e-9, after = t >= p->pulse_end;
            for (int l = 0; l < n_laws; l++) {                      /* the logged sample k: fly_batch's metrics */
                if (!active[l]) continue;
                double *o = out + ((size_t)ip * n_laws + l) * stride, min_f = 0.0;
                for (int f = 0; f < n_f; f++) {
                    int v = 1 + l * n_f + f;
                    const double *xf = x[v], *d = offs + 3 * f;
                    double e0 = (x[0][0] - xf[0]) - d[0], e1 = (x[0][2] - xf[2]) - d[1], e2 = (x[0][4] - xf[4]) - d[2];
                    err[v] = sqrt(e0 * e0 + e1 * e1 + e2 * e2);
                    double ct = tr[v].cphi * tr[v].cth;
                    min_f = f == 0 ? ct : np_min(min_f, ct);
                    double *fo = o + OUT_FIXED + OUT_PER_FOLLOWER * f;
                    if (in_window) { fo[0] += err[v] * err[v]; fo[1] = np_max(fo[1], err[v]); }
                    if (after && err[v] >= threshold) fo[2] = k;
                    fo[3] = err[v];
                }
                o[0] = np_min(o[0], min_f);
                count[l] += in_window;
            }
            if (k == steps) break;
            /* the leader on the circle (AscendingCircle.sample), d = 0 */
            double ang = 0.5 * PI + w * t, ca = cos(ang), sa = sin(ang);
            double ref[3][5] = {{p->cx + r * ca, -r * w * sa, -r * w2 * ca, r * w3 * sa, r * w4 * ca},
                                {p->cy + r * sa, r * w * ca, -r * w2 * sa, -r * w3 * ca, r * w4 * sa},
                                {p->z0 + p->climb * t, p->climb, 0.0, 0.0, 0.0}};
            double rest[3][5] = {{0.0}};
            command(lead_law, &ls[0], ref, rest, x[0], &tr[0], acc[0], lead_yaw, dt, p, &cmd[0]);
            double seen[3][5];                                       /* Assumption 1 */
            for (int a = 0; a < 3; a++) {
                seen[a][0] = x[0][2 * a]; seen[a][1] = x[0][2 * a + 1]; seen[a][2] = acc[0][a];
                seen[a][3] = cmd[0].jerk_cmd[a]; seen[a][4] = cmd[0].snap_cmd[a];
            }
            for (int v = 1; v < n_v; v++) {
                int l = (v - 1) / n_f, f = (v - 1) % n_f;
                if (!active[l]) continue;
                double d[3][5] = {{offs[3 * f]}, {offs[3 * f + 1]}, {offs[3 * f + 2]}};
                command(laws[l], &ls[v], seen, d, x[v], &tr[v], acc[v], yaw_ref, dt, p, &cmd[v]);
            }
            for (int v = 0; v < n_v; v++) {
                int run_v = v == 0 ? 0 : 1 + (v - 1) % n_f;         /* the vehicle's index in its run */
                if (v > 0 && !active[(v - 1) / n_f]) continue;
                double u[4], force[3] = {0.0, 0.0, 0.0};
                u[0] = cmd[v].u1;
                attitude(x[v], &cmd[v], feedforward, p, u);
                for (int j = 0; j < n_pulses; j++) {                 /* simulate.external_force */
                    const double *q = pl + 5 * j;
                    if (targets[j * n_run + run_v] && q[0] <= t && t < q[1]) {
                        force[0] = force[0] + q[2]; force[1] = force[1] + q[3]; force[2] = force[2] + q[4];
                    }
                }
                rk4(x[v], &tr[v], dt, u, force, p);
                translational(&tr[v], u[0], force, p, acc[v]);
            }
            int lead_why = divergence(x[0]), lead_lost = -1;
            for (int l = 0; l < n_laws; l++) {                      /* simulate's checks, per run */
                if (!active[l]) continue;
                double *o = out + ((size_t)ip * n_laws + l) * stride;
                if (isnan(o[1])) {
                    for (int f = -1; f < n_f; f++) {
                        int reason = f < 0 ? lead_why : divergence(x[1 + l * n_f + f]);
                        if (reason) { o[1] = t + dt; o[2] = f + 1; o[3] = reason - 1; break; }
                    }
                }
                if (!isnan(o[1])) {
                    if (lead_lost < 0) lead_lost = lost(x[0]);
                    int any = lead_lost;
                    for (int f = 0; f < n_f && !any; f++) any = lost(x[1 + l * n_f + f]);
                    if (any) { o[4] = k; active[l] = 0; n_active--; }
                }
            }
            if (n_active == 0) break;
        }
        for (int l = 0; l < n_laws; l++) out[((size_t)ip * n_laws + l) * stride + 5] = count[l];
    }
    return 0;
}
