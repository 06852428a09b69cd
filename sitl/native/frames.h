/* flightcore/frames.py's quaternion conversions in C, expression for expression, for the kernels
 * that reproduce the Python path bit for bit (setpoint_fit.h, telemetry_values.h). */
#ifndef STT_FRAMES_H
#define STT_FRAMES_H
#include <math.h>

#include "pyfloat.h"

/* frames.quat_multiply (Hamilton, w, x, y, z) */
static inline void quat_multiply(const double *a, const double *b, double *out) {
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
}

/* flightcore/frames.py: quat_ned_frd_to_enu_flu then euler_from_quat */
static void angles_from_ned_frd(const double *q, double *angles) {
    static const double ned_from_enu_conj[4] = {0.0, -0.7071067811865476, -0.7071067811865476, -0.0};
    static const double flu_from_frd_conj[4] = {0.0, -1.0, -0.0, -0.0};
    double t[4], o[4];
    quat_multiply(ned_from_enu_conj, q, t);
    quat_multiply(t, flu_from_frd_conj, o);
    if (!(o[0] >= 0.0)) { o[0] = -o[0]; o[1] = -o[1]; o[2] = -o[2]; o[3] = -o[3]; }
    double w = o[0], x = o[1], y = o[2], z = o[3];
    double sin_theta = 2.0 * (w * y - z * x);
    angles[1] = asin(py_max(-1.0, py_min(1.0, sin_theta)));
    angles[0] = atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y));
    angles[2] = atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z));
}

/* frames.quat_from_euler then quat_enu_flu_to_ned_frd */
static void quat_ned_frd_from_euler(double phi, double theta, double psi, double *out) {
    static const double ned_from_enu[4] = {0.0, 0.7071067811865476, 0.7071067811865476, 0.0};
    static const double flu_from_frd[4] = {0.0, 1.0, 0.0, 0.0};
    double cf = cos(phi / 2), sf = sin(phi / 2), ct = cos(theta / 2), st = sin(theta / 2);
    double cp = cos(psi / 2), sp = sin(psi / 2);
    double q[4] = {cf * ct * cp + sf * st * sp, sf * ct * cp - cf * st * sp, cf * st * cp + sf * ct * sp,
                   cf * ct * sp - sf * st * cp};
    if (!(q[0] >= 0.0)) { q[0] = -q[0]; q[1] = -q[1]; q[2] = -q[2]; q[3] = -q[3]; }
    double t[4];
    quat_multiply(ned_from_enu, q, t);
    quat_multiply(t, flu_from_frd, out);
    if (!(out[0] >= 0.0)) { out[0] = -out[0]; out[1] = -out[1]; out[2] = -out[2]; out[3] = -out[3]; }
}

#endif
