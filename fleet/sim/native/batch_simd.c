/* batch_kernel.c's closed loop across drones: four drones per vector (GCC vector extensions, which
 * the build lowers to AVX or SSE lanes), for `fleet bench batch --engine simd`.
 *
 * Same law, attitude and model, expression for expression, as closed_loop in batch_kernel.c; what
 * differs is the elementary functions: sin, cos and atan here are vector polynomials (Cephes'
 * sin.c and atan.c coefficients, Cody-Waite reduction), not libm, so a result may differ from
 * libm's in the last bit. The SIMD kernel is therefore held within 1e-12 of the scalar kernel,
 * state by state and drone by drone (tests/unit/fleet/test_batch_simd.py), not bit for bit. The
 * circle's reference is still libm's (one value per step, shared by every drone).
 *
 * Each block of four drones flies all `steps` steps before the next block starts: the drones do not
 * interact, so the order changes nothing but keeps a block's state in registers.
 */
#include <math.h>
#include <stdlib.h>

#include "pyfloat.h"      /* flightlink/native/ */
#include "batch_params.h"

#define W 4
typedef double vd __attribute__((vector_size(8 * W)));
typedef long long vl __attribute__((vector_size(8 * W)));


static inline vd splat(double v) { return (vd){v, v, v, v}; }
static inline vd pick(vl mask, vd a, vd b) { return (vd)(((vl)a & mask) | ((vl)b & ~mask)); }
static inline vd vfloor(vd a) {
    vd r;
    for (int i = 0; i < W; i++) r[i] = floor(a[i]);
    return r;
}
static inline vd vabs(vd a) {
    const long long m = 0x7fffffffffffffffLL;
    return (vd)((vl)a & (vl){m, m, m, m});
}

/* Cephes sin.c: |x| reduced by pi/4 in three parts (exact to ~1e5 rad), the quadrant from the octant */
static const double SINCOF[6] = {1.58962301576546568060E-10, -2.50507477628578072866E-8, 2.75573136213857245213E-6,
                                 -1.98412698295895385996E-4, 8.33333333332211858878E-3, -1.66666666666666307295E-1};
static const double COSCOF[6] = {-1.13585365213876817300E-11, 2.08757008419747316778E-9, -2.75573141792967388112E-7,
                                 2.48015872888517045348E-5, -1.38888888888730564116E-3, 4.16666666666665929218E-2};
#define DP1 7.85398125648498535156E-1
#define DP2 3.77489470793079817668E-8
#define DP3 2.69515142907905952645E-15
#define FOUR_OVER_PI 1.27323954473516268615

static inline vd poly5(vd z, const double *c) {
    vd r = splat(c[0]);
    for (int k = 1; k < 6; k++) r = r * z + splat(c[k]);
    return r;
}

static void vsincos(vd x, vd *s, vd *c) {
    vl negative = x < splat(0.0);
    vd a = vabs(x);
    vd y = vfloor(a * splat(FOUR_OVER_PI));
    vd odd = y - splat(2.0) * vfloor(y * splat(0.5));          /* 0 or 1 */
    y = y + odd;                                                /* even: z in [-pi/4, pi/4] */
    vd q = y * splat(0.5) - splat(4.0) * vfloor(y * splat(0.125));   /* quadrant 0..3 */
    vd z = ((a - y * splat(DP1)) - y * splat(DP2)) - y * splat(DP3);
    vd zz = z * z;
    vd ps = z + z * (zz * poly5(zz, SINCOF));
    vd pc = splat(1.0) - zz * splat(0.5) + zz * zz * poly5(zz, COSCOF);
    vl q1 = q == splat(1.0), q2 = q == splat(2.0), q3 = q == splat(3.0), swap = q1 | q3;
    vd sv = pick(swap, pc, ps), cv = pick(swap, ps, pc);
    vl s_neg = (q2 | q3) ^ negative, c_neg = q1 | q2;
    *s = pick(s_neg, -sv, sv);
    *c = pick(c_neg, -cv, cv);
}

/* Cephes atan.c */
static const double ATAN_P[5] = {-8.750608600031904122785E-1, -1.615753718733365076637E1, -7.500855792314704667340E1,
                                 -1.228866684490136173410E2, -6.485021904942025371773E1};
static const double ATAN_Q[5] = {2.485846490142306297962E1, 1.650270098316988542046E2, 4.328810604912902668951E2,
                                 4.853903996359136964868E2, 1.945506571482613964425E2};
#define T3P8 2.41421356237309504880
#define MOREBITS 6.123233995736765886130E-17

static vd vatan(vd x) {
    vl negative = x < splat(0.0);
    vd a = vabs(x);
    vl big = a > splat(T3P8), mid = (a > splat(0.66)) & ~big;
    vd t = pick(big, splat(-1.0) / a, pick(mid, (a - splat(1.0)) / (a + splat(1.0)), a));
    vd y0 = pick(big, splat(PI / 2.0), pick(mid, splat(PI / 4.0), splat(0.0)));
    vd extra = pick(big, splat(MOREBITS), pick(mid, splat(0.5 * MOREBITS), splat(0.0)));
    vd z = t * t;
    vd p = splat(ATAN_P[0]);
    for (int k = 1; k < 5; k++) p = p * z + splat(ATAN_P[k]);
    vd qv = z + splat(ATAN_Q[0]);
    for (int k = 1; k < 5; k++) qv = qv * z + splat(ATAN_Q[k]);
    z = z * p / qv;
    z = t * z + t + extra;
    vd r = y0 + z;
    return pick(negative, -r, r);
}

/* pyfloat.h wrap_pi: (a + pi) mod 2pi - pi, exact in the common case x in [0, 2pi), libm's otherwise */
static inline vd vwrap_pi(vd a) {
    vd x = a + splat(PI), r = x - splat(PI);
    vl inside = (x >= splat(0.0)) & (x < splat(TWO_PI));
    for (int i = 0; i < W; i++)
        if (!inside[i]) r[i] = wrap_pi(a[i]);
    return r;
}

static inline vd vclamp(vd v, double lim) {
    v = pick(v < splat(-lim), splat(-lim), v);
    return pick(v > splat(lim), splat(lim), v);
}

static inline void atan_chain(vd v, vd v_dot, vd v_ddot, vd *o, vd *o_dot, vd *o_ddot) {
    vd den = splat(1.0) + v * v;
    *o = vatan(v);
    *o_dot = v_dot / den;
    *o_ddot = v_ddot / den - splat(2.0) * v * v_dot * v_dot / (den * den);
}

static inline void channel(const double *l, vd d0, vd pos, vd vel, vd acc, double ka, double kb,
                           vd *a_out, vd *adot_out, vd *addot_out) {
    const vd d1 = splat(0.0), d2 = d1, d3 = d1, d4 = d1, Ka = splat(ka), Kb = splat(kb);
    vd e1 = (splat(l[0]) - pos) - d0;
    vd e1_dot = (splat(l[1]) - vel) - d1;
    vd vbar = -Ka * e1 + d1;
    vd e2 = (splat(l[1]) - vel) - vbar;
    vd vbar_dot = -Ka * e1_dot + d2;
    vd a = splat(l[2]) + Kb * e2 - vbar_dot + e1;
    vd e1_ddot = (splat(l[2]) - acc) - d2;
    vd a_dot = splat(l[3]) + Kb * (e1_ddot + Ka * e1_dot) - (-Ka * e1_ddot + d3) + e1_dot;
    vd e1_dddot = (splat(l[3]) - a_dot) - d3;
    vd a_ddot = splat(l[4]) + Kb * (e1_dddot + Ka * e1_ddot) - (-Ka * e1_dddot + d4) + e1_ddot;
    *a_out = a; *adot_out = a_dot; *addot_out = a_ddot;
}

/* model (7) at x, whose roll, pitch and yaw have cosines c[] and sines s[] */
static inline void deriv(const vd *x, const vd *c, const vd *s, vd u1, vd u2, vd u3, vd u4, const Params *p, vd *k) {
    vd thrust = u1 * splat(p->inv_mass), zero = splat(0.0) * splat(p->inv_mass);
    k[0] = x[1];
    k[1] = (c[0] * s[1] * c[2] + s[0] * s[2]) * thrust + zero;
    k[2] = x[3];
    k[3] = (c[0] * s[1] * s[2] - s[0] * c[2]) * thrust + zero;
    k[4] = x[5];
    k[5] = (c[0] * c[1]) * thrust - splat(p->gravity) + zero;
    k[6] = x[7];
    k[7] = x[9] * x[11] * splat(p->roll_coupling) - splat(p->roll_gyro) * x[9] * splat(0.0) + u2 * splat(p->inv_ixx);
    k[8] = x[9];
    k[9] = x[11] * x[7] * splat(p->pitch_coupling) + splat(p->pitch_gyro) * x[7] * splat(0.0) + u3 * splat(p->inv_iyy);
    k[10] = x[11];
    k[11] = x[9] * x[7] * splat(p->yaw_coupling) + u4 * splat(p->inv_izz);
}

static inline void angles(const vd *x, vd *c, vd *s) {
    vsincos(x[6], &s[0], &c[0]);
    vsincos(x[8], &s[1], &c[1]);
    vsincos(x[10], &s[2], &c[2]);
}

/* `steps` steps of dt from time t0 for n drones; slot i = circle + grid[(0..2) * n + i] */
void closed_loop_simd(int n, int steps, double dt, double t0, double *chi, double *acc, const double *grid,
                      const Params *p) {
    const double hh = 0.5 * dt, h6 = dt / 6.0, r = p->radius, w = p->omega;
    const double w2 = w * w, w3 = w2 * w, w4 = w2 * w2;
    double (*L)[3][5] = malloc(sizeof(double[3][5]) * (size_t)(steps > 0 ? steps : 1));
    if (!L) return;
    for (int s = 0; s < steps; s++) {                           /* the reference: libm, as closed_loop */
        double t = t0 + s * dt;
        double ang = 0.5 * PI + w * t, ca = cos(ang), sa = sin(ang);
        double row[3][5] = {{p->cx + r * ca, -r * w * sa, -r * w2 * ca, r * w3 * sa, r * w4 * ca},
                            {p->cy + r * sa, r * w * ca, -r * w2 * sa, -r * w3 * ca, r * w4 * sa},
                            {p->z0 + p->climb * t, p->climb, 0.0, 0.0, 0.0}};
        for (int a = 0; a < 3; a++) for (int k = 0; k < 5; k++) L[s][a][k] = row[a][k];
    }
    const vd HH = splat(hh), H6 = splat(h6), DT = splat(dt), TWO = splat(2.0);
    for (int i0 = 0; i0 < n; i0 += W) {
        int lanes = n - i0 < W ? n - i0 : W;
        vd x[12], av[3] = {{0.0}}, g[3] = {{0.0}};
        for (int j = 0; j < 12; j++)
            for (int l = 0; l < W; l++) x[j][l] = chi[j * n + i0 + (l < lanes ? l : lanes - 1)];
        for (int a = 0; a < 3; a++)
            for (int l = 0; l < W; l++) {
                int i = i0 + (l < lanes ? l : lanes - 1);
                av[a][l] = acc[a * n + i];
                g[a][l] = -grid[a * n + i];                         /* d_i = -grid_i */
            }
        vd c[3], sn[3];
        angles(x, c, sn);
        for (int s = 0; s < steps; s++) {
            vd ax, axd, axdd, ay, ayd, aydd, az, azd, azdd;
            channel(L[s][0], g[0], x[0], x[1], av[0], p->k3, p->k4, &ax, &axd, &axdd);
            channel(L[s][1], g[1], x[2], x[3], av[1], p->k3, p->k4, &ay, &ayd, &aydd);
            channel(L[s][2], g[2], x[4], x[5], av[2], p->k1, p->k2, &az, &azd, &azdd);
            vd s_val = az + splat(p->gravity), s_dot = azd, s_ddot = azdd;     /* (19), guarded */
            vl low = s_val < splat(p->min_collective);
            s_val = pick(low, splat(p->min_collective), s_val);
            s_dot = pick(low, splat(0.0), s_dot);
            s_ddot = pick(low, splat(0.0), s_ddot);
            vd yaw_rate = x[11], yaw_accel = splat(0.0), cpsi = c[2], spsi = sn[2];
            vd n1 = cpsi * ax + spsi * ay, n2 = spsi * ax - cpsi * ay;     /* (29) */
            vd m1 = cpsi * axd + spsi * ayd, m2 = spsi * axd - cpsi * ayd;
            vd q1 = cpsi * axdd + spsi * aydd, q2 = spsi * axdd - cpsi * aydd;
            vd n1_dot = m1 - yaw_rate * n2, n2_dot = m2 + yaw_rate * n1;
            vd n1_ddot = q1 - yaw_rate * m2 - yaw_accel * n2 - yaw_rate * n2_dot;
            vd n2_ddot = q2 + yaw_rate * m1 + yaw_accel * n1 + yaw_rate * n1_dot;
            vd inv_s = splat(1.0) / s_val;
            vd w1 = n1 * inv_s, wr = n2 * inv_s;
            vd w1_dot = (n1_dot - w1 * s_dot) * inv_s, wr_dot = (n2_dot - wr * s_dot) * inv_s;
            vd w1_ddot = (n1_ddot - TWO * w1_dot * s_dot - w1 * s_ddot) * inv_s;
            vd wr_ddot = (n2_ddot - TWO * wr_dot * s_dot - wr * s_ddot) * inv_s;
            vd th_d, th_dot, th_ddot, ph_d, ph_dot, ph_ddot;               /* (34), (35) */
            atan_chain(w1, w1_dot, w1_ddot, &th_d, &th_dot, &th_ddot);
            vd cth, sth;
            vsincos(th_d, &sth, &cth);
            vd q = wr * cth;
            vd q_dot = wr_dot * cth - wr * sth * th_dot;
            vd q_ddot = wr_ddot * cth - TWO * wr_dot * sth * th_dot - wr * (cth * th_dot * th_dot + sth * th_ddot);
            atan_chain(q, q_dot, q_ddot, &ph_d, &ph_dot, &ph_ddot);
            vd phc = vclamp(x[6], p->max_tilt_rad), thc = vclamp(x[8], p->max_tilt_rad);
            vl same = (phc == x[6]) & (thc == x[8]);
            vd cphc = c[0], cthc = c[1];
            for (int l = 0; l < W; l++)
                if (!same[l]) { cphc[l] = cos(phc[l]); cthc[l] = cos(thc[l]); }
            vd t1 = cphc * cthc * splat(p->inv_mass);
            vd u1 = s_val / t1;                                             /* (15) */
            /* -- attitude (36)-(44), Omega_r = 0 -- */
            vd f1 = x[9] * x[11] * splat(p->roll_coupling) - splat(p->roll_gyro) * x[9] * splat(0.0);
            vd f2 = x[11] * x[7] * splat(p->pitch_coupling) + splat(p->pitch_gyro) * x[7] * splat(0.0);
            vd f3 = x[9] * x[7] * splat(p->yaw_coupling);
            vd e1 = vwrap_pi(x[6] - ph_d), e2 = x[7] - (-splat(p->k7) * e1 + ph_dot);
            vd vdot = -splat(p->k7) * (x[7] - ph_dot) + ph_ddot;
            vd u2 = splat(p->ixx) * (-splat(p->k8) * e2 - f1 + vdot - e1);
            e1 = vwrap_pi(x[8] - th_d); e2 = x[9] - (-splat(p->k9) * e1 + th_dot);
            vdot = -splat(p->k9) * (x[9] - th_dot) + th_ddot;
            vd u3 = splat(p->iyy) * (-splat(p->k10) * e2 - f2 + vdot - e1);
            e1 = vwrap_pi(x[10] - splat(0.0)); e2 = x[11] - (-splat(p->k11) * e1 + splat(0.0));
            vdot = -splat(p->k11) * (x[11] - splat(0.0)) + splat(0.0);
            vd u4 = splat(p->izz) * (-splat(p->k12) * e2 - f3 + vdot - e1);
            /* -- RK4 of (7); the first stage at x reuses its angles' cos and sin -- */
            vd k1[12], k2[12], k3[12], k4[12], y[12], cy[3], sy[3];
            deriv(x, c, sn, u1, u2, u3, u4, p, k1);
            for (int j = 0; j < 12; j++) y[j] = x[j] + HH * k1[j];
            angles(y, cy, sy);
            deriv(y, cy, sy, u1, u2, u3, u4, p, k2);
            for (int j = 0; j < 12; j++) y[j] = x[j] + HH * k2[j];
            angles(y, cy, sy);
            deriv(y, cy, sy, u1, u2, u3, u4, p, k3);
            for (int j = 0; j < 12; j++) y[j] = x[j] + DT * k3[j];
            angles(y, cy, sy);
            deriv(y, cy, sy, u1, u2, u3, u4, p, k4);
            for (int j = 0; j < 12; j++) x[j] = x[j] + H6 * (k1[j] + TWO * (k2[j] + k3[j]) + k4[j]);
            angles(x, c, sn);
            vd thrust = u1 * splat(p->inv_mass), zero = splat(0.0) * splat(p->inv_mass);
            av[0] = (c[0] * sn[1] * c[2] + sn[0] * sn[2]) * thrust + zero;
            av[1] = (c[0] * sn[1] * sn[2] - sn[0] * c[2]) * thrust + zero;
            av[2] = (c[0] * c[1]) * thrust - splat(p->gravity) + zero;
        }
        for (int l = 0; l < lanes; l++) {
            for (int j = 0; j < 12; j++) chi[j * n + i0 + l] = x[j][l];
            for (int a = 0; a < 3; a++) acc[a * n + i0 + l] = av[a][l];
        }
    }
    free(L);
}
