/* Reading the datagrams of MAVLink 2 frames an agent receives at 100 Hz (a vehicle's tick of
 * telemetry: ODOMETRY and HIGHRES_IMU) in C, for fleet/live/agent/native/telemetry.py: read_frames
 * (flightlink/native/frame_reader.h, shared with the vehicle's setpoint reader). A datagram that is not
 * wholly good frames of the kinds asked for is refused whole (-1) and the caller parses it with
 * pymavlink, which drops and counts what is bad, as before (tests/unit/fleet/live/test_telemetry_frames.py
 * checks both readers on good and bad input).
 *
 * own_state is fleet/live/agent/estimate.py's from_telemetry on the values read: the agent's
 * own state from ODOMETRY and the specific force, bit for bit (tests/unit/fleet/live/test_telemetry_frames.py).
 *
 * AgentClock is fleet/live/agent/telemetry_clock.py's TelemetryClock (the samples' wall stamps and
 * the two newest IMU samples), and agent_poll a whole VehicleLink.poll for the datagrams that are
 * a tick's telemetry: one call from the socket to the estimates (tests/integration/test_agent_receive.py).
 */
#define _GNU_SOURCE
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "frames.h"      /* flightlink/native/ */
#include "frame_reader.h"      /* flightlink/native/ */
#include "udp_batch.h"      /* flightlink/native/ */

/* The frames of a datagram (frame_reader.h has the row layout), or -1 for the Python path. */
int read_frames(const uint8_t *data, int len, const ReadKind *kinds, int n_kinds, double *out, int max_frames,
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

int agent_receive(AgentRead *c, const ReadKind *kinds, double *rows) {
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

/* telemetry_clock.py TelemetryClock: its stamp() min-queue is a ring of CLOCK_RING (arrival,
 * offset) pairs, which holds CLOCK_WINDOW_S (2.5 s) of samples at up to 800 Hz (the agent asks
 * for 100 Hz; a full ring forgets its oldest pair). Python's min(a, b) and max(a, b) keep a unless b < a (b > a),
 * which decides where a NaN goes; the expressions below are written that way. */
#define CLOCK_RING 2048
typedef struct {
    int32_t sysid, sim_clock, odometry_kind, imu_kind;
    double gravity, window_s, jump_s, extrapolation_s;
    int32_t has_prev, has_last;
    double prev_t, prev_f[3], last_t, last_f[3];
    int32_t head, count;
    double clock_offset;                        /* NaN until the first stamp */
    /* agent_poll's results: datagrams handled here, estimates written, frames accepted and whether
     * any was (then peer_ip, peer_port: the sender of the last one, host order) */
    int32_t handled, estimates, rx, accepted;
    uint32_t peer_ip;
    int32_t peer_port;
    double arrival[CLOCK_RING], offset[CLOCK_RING];
} AgentClock;

#define RING_AT(k, i) (((k)->head + (i)) % CLOCK_RING)

static double clock_stamp(AgentClock *k, double sim, double arrival) {
    double offset = arrival - sim;
    if (k->count && offset > k->offset[k->head] + k->jump_s) k->count = 0;   /* went back or skipped */
    while (k->count && k->offset[RING_AT(k, k->count - 1)] >= offset) k->count--;
    if (k->count == CLOCK_RING) { k->head = RING_AT(k, 1); k->count--; }
    k->arrival[RING_AT(k, k->count)] = arrival;
    k->offset[RING_AT(k, k->count)] = offset;
    k->count++;
    while (k->count > 1 && arrival - k->arrival[k->head] > k->window_s) { k->head = RING_AT(k, 1); k->count--; }
    k->clock_offset = k->offset[k->head];
    return sim + k->clock_offset;
}

static void clock_imu_at(const AgentClock *k, double t, double *f) {
    if (!k->has_last) { f[0] = 0.0; f[1] = 0.0; f[2] = -k->gravity; return; }
    if (!k->has_prev || k->last_t <= k->prev_t) { memcpy(f, k->last_f, sizeof k->last_f); return; }
    double span = k->last_t - k->prev_t;
    double a = (t - k->last_t) / span, b = k->extrapolation_s / span;
    double m = b < a ? b : a;                   /* min(a, b) */
    double w = m > -1.0 ? m : -1.0;             /* max(-1.0, m) */
    for (int i = 0; i < 3; i++) f[i] = k->last_f[i] + w * (k->last_f[i] - k->prev_f[i]);
}

/* TelemetryClock.imu: v is a HIGHRES_IMU row's values (time_usec, xacc, yacc, zacc) */
void clock_imu(AgentClock *k, const double *v) {
    k->has_prev = k->has_last;
    k->prev_t = k->last_t;
    memcpy(k->prev_f, k->last_f, sizeof k->last_f);
    k->has_last = 1;
    k->last_t = v[0] * 1e-6;
    memcpy(k->last_f, v + 1, sizeof k->last_f);
}

/* TelemetryClock.odometry: v is an ODOMETRY row's values (time_usec, x, y, z, q[4], vx, vy, vz,
 * rollspeed, pitchspeed, yawspeed); est the OwnEstimate: stamp, sim, chi[12], acc[3], rates[3], rx */
void clock_odometry(AgentClock *k, const double *v, double now, double *est) {
    double sim = v[0] * 1e-6, in[17];
    est[0] = k->sim_clock ? sim : clock_stamp(k, sim, now);
    est[1] = sim;
    memcpy(in, v + 1, 13 * sizeof(double));
    clock_imu_at(k, sim, in + 13);
    in[16] = k->gravity;
    own_state(in, est + 2);
    est[20] = k->sim_clock ? sim : now;
}

#define ESTIMATE_SIZE 21

/* VehicleLink.poll for the datagrams read_frames reads (each frame of another system skipped, as
 * there): every datagram waiting, read, and the leading ones that are wholly frames of the kinds
 * asked handled here at wall time now: estimates into est (ESTIMATE_SIZE each). The datagram at
 * k->handled (if below the count returned) and all after it are left to Python, in order. */
int agent_poll(AgentRead *c, const ReadKind *kinds, double *rows, AgentClock *k, double now, double *est) {
    int n = agent_receive(c, kinds, rows);
    k->handled = k->estimates = k->rx = k->accepted = 0;
    const double *at = rows;
    for (int i = 0; i < n && c->frames[i] >= 0; i++, k->handled++) {
        for (int j = 0; j < c->frames[i]; j++, at += c->stride) {
            if ((int)at[1] != k->sysid) continue;
            k->rx++;
            k->accepted = 1;
            k->peer_ip = c->ip[i];
            k->peer_port = c->port[i];
            if ((int)at[0] == k->odometry_kind) clock_odometry(k, at + 5, now, est + ESTIMATE_SIZE * k->estimates++);
            else if ((int)at[0] == k->imu_kind) clock_imu(k, at + 5);
        }
    }
    return n;
}

/* VehicleLink.attitude_target's SET_ATTITUDE_TARGET, framed as flightlink/fastpack.py frames it
 * (unsigned) and sent to the link's peer in one call. v: time_boot_ms, seq, type_mask, q[4] (NED
 * <- FRD), body rates FRD[3], thrust. Returns the bytes sent; -1 when struct.pack would refuse a
 * value (time_boot_ms or type_mask out of its type, a float beyond float32's range), and Python's
 * path handles it (and raises as before); -2 when sendto failed (Python's send returns there too). */
typedef struct {
    int32_t fd, sysid, compid, target_system, target_component, msgid, crc_extra, peer_port;
    uint32_t peer_ip;
} SetpointLink;

#define SET_ATTITUDE_TARGET_LEN 39

int send_attitude_target(const SetpointLink *s, const double *v) {
    double ms = v[0], mask = v[2];
    if (!(ms >= 0.0 && ms <= 4294967295.0) || !(mask >= 0.0 && mask <= 255.0)) return -1;
    uint8_t payload[SET_ATTITUDE_TARGET_LEN], frame[MAVLINK_HEADER_LEN + SET_ATTITUDE_TARGET_LEN + 2];
    uint32_t t = (uint32_t)ms;
    memcpy(payload, &t, 4);
    for (int i = 0; i < 8; i++)                 /* q[4], the three body rates, thrust */
        if (mavlink_pack_float(payload + 4 + 4 * i, v[3 + i]) < 0) return -1;
    payload[36] = (uint8_t)s->target_system;
    payload[37] = (uint8_t)s->target_component;
    payload[38] = (uint8_t)mask;
    int n = mavlink2_frame(frame, payload, SET_ATTITUDE_TARGET_LEN, (int)v[1], s->sysid, s->compid, s->msgid,
                           s->crc_extra);
    if (udp_send(s->fd, frame, (size_t)n, s->peer_ip, s->peer_port) < 0) return -2;
    return n;
}

/* a follower in steady flight, whole (fleet/live/agent/native/follower.py) */
#include "follower_cycle.h"
