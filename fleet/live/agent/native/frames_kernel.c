/* Reading the datagrams of MAVLink 2 frames an agent receives at 100 Hz (a vehicle's tick of
 * telemetry: ODOMETRY and HIGHRES_IMU) in C, for fleet/live/agent/telemetry_kernel.py: read_frames
 * (sitl/native/frame_reader.h, shared with the vehicle's setpoint reader). A datagram that is not
 * wholly good frames of the kinds asked for is refused whole (-1) and the caller parses it with
 * pymavlink, which drops and counts what is bad, as before (tests/unit/test_telemetry_frames.py
 * checks both readers on good and bad input).
 *
 * own_state is fleet/live/agent/estimate.py's from_telemetry on the values read: the agent's
 * own state from ODOMETRY and the specific force, bit for bit (tests/unit/test_telemetry_frames.py).
 */
#define _GNU_SOURCE
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "../../../../sitl/native/frames.h"
#include "../../../../sitl/native/frame_reader.h"
#include "../../../../sitl/native/udp_batch.h"

/* The frames of a datagram (frame_reader.h has the row layout), or -1 for the Python path. */
int read_frames(const uint8_t *data, int len, const Kind *kinds, int n_kinds, double *out, int max_frames,
                int stride) {
    return mavlink_read_frames(data, len, kinds, n_kinds, out, max_frames, stride);
}

/* Every datagram waiting on the agent's socket (udp_batch.h), each read as read_frames reads one:
 * frames[i] rows of datagram i follow those of datagram i - 1 in rows (max_frames each at most),
 * or -1: the Python path parses it (its bytes at udp_buffer(i)). Returns the datagram count, 0
 * when none waited, -1 on an error (errno in error). */
typedef struct {
    int32_t fd, max_datagrams, n_kinds, max_frames, stride, error;
    int32_t frames[UDP_MAX_DATAGRAMS];
    int32_t len[UDP_MAX_DATAGRAMS];
    uint32_t ip[UDP_MAX_DATAGRAMS];
    int32_t port[UDP_MAX_DATAGRAMS];
} AgentRead;

int agent_receive(AgentRead *c, const Kind *kinds, double *rows) {
    int n = udp_receive(c->fd, c->max_datagrams, c->len, c->ip, c->port, &c->error);
    double *at = rows;
    for (int i = 0; i < n; i++) {
        c->frames[i] = mavlink_read_frames(udp_buffers[i], c->len[i], kinds, c->n_kinds, at, c->max_frames, c->stride);
        if (c->frames[i] > 0) at += (long)c->frames[i] * c->stride;
    }
    return n;
}

/* estimate.from_telemetry: in [0..2] position NED, [3..6] q NED<-FRD, [7..9] velocity FRD,
 * [10..12] body rates FRD, [13..15] specific force FRD, [16] gravity; out [0..11] chi of (7),
 * [12..14] the world acceleration ENU, [15..17] the body rates FLU */
void own_state(const double *in, double *out) {
    double a[3];
    angles_from_ned_frd(in + 3, a);             /* euler_from_quat(quat_ned_frd_to_enu_flu(q)) */
    double phi = a[0], theta = a[1], psi = a[2];
    double cf = cos(phi), sf = sin(phi), ct = cos(theta), st = sin(theta), cp = cos(psi), sp = sin(psi);
    double r[3][3];
    rotation_matrix(cf, sf, ct, st, cp, sp, r);
    double v[3] = {in[7], -in[8], -in[9]}, f[3] = {in[13], -in[14], -in[15]};   /* frd_to_flu */
    double p = in[10], q = -in[11], w = -in[12];
    double vel[3], acc[3];
    for (int i = 0; i < 3; i++) {
        vel[i] = r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2];
        acc[i] = r[i][0] * f[0] + r[i][1] * f[1] + r[i][2] * f[2];
    }
    acc[2] = acc[2] - in[16];                   /* a = R f - g e3 */
    double rates[3];
    euler_rates_from_body_rates(cf, sf, ct, tan(theta), p, q, w, rates);
    double pos[3] = {in[1], in[0], -in[2]};     /* ned_to_enu */
    for (int i = 0; i < 3; i++) {
        out[2 * i] = pos[i]; out[2 * i + 1] = vel[i];
        out[6 + 2 * i] = a[i]; out[7 + 2 * i] = rates[i];
        out[12 + i] = acc[i];
    }
    out[15] = p; out[16] = q; out[17] = w;
}
