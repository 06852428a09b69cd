/* The parameters of the bench's batch closed loop (fleet/sim/native/batch.py Params), shared by the
 * scalar kernel (batch_kernel.c) and the SIMD one (batch_simd.c). */
#ifndef STT_BATCH_PARAMS_H
#define STT_BATCH_PARAMS_H

typedef struct {
    double inv_mass, gravity, roll_coupling, pitch_coupling, yaw_coupling, roll_gyro, pitch_gyro;
    double inv_ixx, inv_iyy, inv_izz, ixx, iyy, izz;
    double k1, k2, k3, k4, min_collective, max_tilt_rad;
    double k7, k8, k9, k10, k11, k12;
    double radius, omega, climb, cx, cy, z0;   /* the circle; omega signed (clockwise < 0) */
} Params;

#endif
