/* A follower in steady formation flight, served in C (fleet/live/agent/native/follower.py): its
 * telemetry read and its VehicleState encoded in one call, and the setpoints of every follower of
 * a leader sample computed and sent in one call. Python keeps the agent's decisions (roles,
 * phases, the leader's freshness, every rare message) and takes this slot's results back into the
 * agent's objects whenever it looks at the agent again (FastFollower.leave).
 *
 * follower_telemetry is Agent.on_telemetry's steady case: VehicleLink._poll_c (agent_poll) and,
 * with a new estimate, Agent.publish's encode_state (flightlink/wire.py: "<2sBBQ30d3B" + texts).
 * follower_commands is Agent.on_leader -> send_setpoint for each follower: AgentCore.command's
 * follower branch (follower_command, stt_kernel.c), attitude_target's thrust, the time_boot_ms,
 * and VehicleLink.attitude_target (send_attitude_target). The same floats and bytes as the Python
 * path (tests/integration/test_fast_follower.py runs both side by side over real UDP and Zenoh).
 */
#ifndef STT_FOLLOWER_CYCLE_H
#define STT_FOLLOWER_CYCLE_H
#include <stdint.h>
#include <string.h>
#include <time.h>

#include "stt_kernel.c"
#include "pyfloat.h"      /* flightlink/native/ */

#define MAX_OWN_AGE_S 0.25                 /* core.py MAX_OWN_AGE_S */
#define LEADER_EXTRAPOLATION_S 0.6         /* core.py LEADER_EXTRAPOLATION_S (= LEADER_TIMEOUT_S) */
#define MAX_LEADER_AHEAD_S 0.25            /* core.py MAX_LEADER_AHEAD_S */
#define AHEAD_FROM_HISTORY_S 0.01          /* leader_samples.py AHEAD_FROM_HISTORY_S */
#define MAX_TRANSPORT_S 0.002              /* estimate.py MAX_TRANSPORT_S */
#define LATENCY_RING 512                   /* latencies kept here between two visits of Python */
#define STATE_TAIL_MAX 800                 /* the three text lengths and the texts of a VehicleState */
#define LEADER_SIZE 16                     /* a leader sample: its Flat (15) and stamp_unix_s */
#define COMMAND_SIZE 35                    /* follower_command's out */

typedef struct {
    /* written by Python when the agent enters (FastFollower.enter) */
    AgentClock *clock;                     /* the link's telemetry clock (frames_kernel.c) */
    SetpointLink *link;                    /* the link's setpoint sender: socket, ids, partner */
    int32_t seq;                           /* the link's MAVLink sequence (VehicleLink.mav.seq) */
    int32_t has_cmd, has_err, has_ref;     /* core.last_command, last_error_m, last_reference_pos exist */
    int32_t flags_base, tail_len;          /* the state's armed and offset flags; its texts */
    uint64_t state_seq;                    /* Agent.seq */
    double params[8];                      /* stt_command's p (stt_native.py NativeStt) */
    double offset[15];                     /* d_i(t), a Flat: constant while the agent is here */
    double yaw[3], max_thrust_n;
    double own[ESTIMATE_SIZE];             /* core.own: the newest estimate */
    double jerk[3], snap[3], e1[3], ref[3];    /* of the last command: the next one's and the state's */
    uint8_t tail[STATE_TAIL_MAX];
    /* what happened here, taken by Python when it leaves */
    int32_t new_own, commands, setpoints, rx, peer_seen, n_latency, datagrams;
    uint32_t peer_ip;
    int32_t peer_port;
    double cmd[COMMAND_SIZE];              /* the last command's follower_command out */
    double law_t, latency_s, leader_stamp;
    double latency_ms[LATENCY_RING];
    int64_t cost_law_ns, cost_in_ns, cost_out_ns;
} FollowerSlot;

static int64_t follower_clock_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (int64_t)t.tv_sec * 1000000000 + t.tv_nsec;
}

static uint8_t *put_f64(uint8_t *at, double v) { memcpy(at, &v, 8); return at + 8; }   /* little-endian hosts */

/* encode_state(...) of Agent.publish for the slot's own estimate: the bytes' length */
static int follower_state(FollowerSlot *s, uint8_t *msg) {
    const double *e = s->own, zero[3] = {0.0, 0.0, 0.0};
    const double *jerk = s->has_cmd ? s->jerk : zero, *snap = s->has_cmd ? s->snap : zero;
    double err = 0.0;
    if (s->has_err) err = sqrt(((0.0 + s->e1[0] * s->e1[0]) + s->e1[1] * s->e1[1]) + s->e1[2] * s->e1[2]);
    s->state_seq++;
    msg[0] = 'V'; msg[1] = 'S'; msg[2] = 1;            /* STATE_MAGIC, SCHEMA */
    msg[3] = (uint8_t)(s->flags_base | (s->has_err ? 4 : 0) | (s->has_ref ? 8 : 0));
    memcpy(msg + 4, &s->state_seq, 8);
    uint8_t *at = msg + 12;
    at = put_f64(at, e[0]); at = put_f64(at, e[1]);                     /* stamp, sim */
    for (int i = 0; i < 3; i++) at = put_f64(at, e[2 + 2 * i]);         /* pos: chi 0, 2, 4 */
    for (int i = 0; i < 3; i++) at = put_f64(at, e[3 + 2 * i]);         /* vel: chi 1, 3, 5 */
    for (int i = 0; i < 3; i++) at = put_f64(at, e[14 + i]);            /* acc */
    for (int i = 0; i < 3; i++) at = put_f64(at, jerk[i]);
    for (int i = 0; i < 3; i++) at = put_f64(at, snap[i]);
    for (int i = 0; i < 3; i++) at = put_f64(at, e[8 + 2 * i]);         /* euler: chi 6, 8, 10 */
    for (int i = 0; i < 3; i++) at = put_f64(at, e[17 + i]);            /* rates FLU */
    for (int i = 0; i < 3; i++) at = put_f64(at, s->offset[i]);
    at = put_f64(at, err);
    for (int i = 0; i < 3; i++) at = put_f64(at, s->has_ref ? s->ref[i] : 0.0);
    memcpy(at, s->tail, (size_t)s->tail_len);
    return (int)(at - msg) + s->tail_len;
}

/* Agent.on_telemetry while the leader is fresh: every datagram waiting (agent_poll, as _poll_c
 * reads the first batch) and, with a new estimate, its state into msg. Returns msg's length (0:
 * no new estimate, nothing to publish), or -1 when Python must go on: a datagram for Python at
 * c->frames' first negative entry (from k->handled on), or a full batch (more may wait). The
 * handled part is done either way: the estimates, rx and the partner are in the slot. */
int follower_telemetry(FollowerSlot *s, AgentRead *c, const ReadKind *kinds, double *rows, double now, double *est,
                       uint8_t *msg) {
    int64_t t0 = follower_clock_ns();
    AgentClock *k = s->clock;
    c->fd = s->link->fd;
    int n = s->datagrams = agent_poll(c, kinds, rows, k, now, est);
    if (k->accepted) {                     /* where setpoints go (VehicleLink._accept) */
        s->link->peer_ip = s->peer_ip = k->peer_ip;
        s->link->peer_port = s->peer_port = k->peer_port;
        s->peer_seen = 1;
    }
    s->rx += k->rx;
    if (k->estimates) {
        memcpy(s->own, est + ESTIMATE_SIZE * (k->estimates - 1), sizeof s->own);
        s->new_own = 1;
    }
    int64_t t1 = follower_clock_ns();
    s->cost_in_ns += t1 - t0;
    if (k->handled < n || n == c->max_datagrams) return -1;
    return k->estimates ? follower_state(s, msg) : 0;
}

/* One follower's setpoint for the leader sample L at wall time now: 0 sent (or sendto failed,
 * which Python counts the same), 1 for Python's path (its own sample too old, the leader's from
 * ahead of its vehicle, whose kept sample of that instant Python flies, a value struct.pack
 * refuses, the latency ring full), with nothing changed. */
static int follower_command_one(FollowerSlot *s, const double *L, double now) {
    const double *e = s->own, zero[3] = {0.0, 0.0, 0.0};
    double stamp = e[0], sim = e[1], rx = e[20];
    if (now - rx > MAX_OWN_AGE_S || s->n_latency >= LATENCY_RING) return 1;
    int64_t t0 = follower_clock_ns();
    double t_vehicle = stamp + py_min(rx - stamp, MAX_TRANSPORT_S) + (now - rx);      /* OwnEstimate.stamp_at */
    if (t_vehicle - L[15] < -AHEAD_FROM_HISTORY_S) return 1;          /* LeaderSamples.at */
    double tau = py_max(0.0, t_vehicle - stamp);
    double lt = py_min(py_max(-MAX_LEADER_AHEAD_S, t_vehicle - L[15]), LEADER_EXTRAPOLATION_S);
    double in[53], out[COMMAND_SIZE];
    memcpy(in, e + 2, 15 * sizeof(double));                            /* chi, acc */
    memcpy(in + 15, s->has_cmd ? s->jerk : zero, 3 * sizeof(double));
    in[18] = tau;
    memcpy(in + 19, L, 15 * sizeof(double));
    in[34] = lt;
    memcpy(in + 35, s->offset, 15 * sizeof(double));
    memcpy(in + 50, s->yaw, 3 * sizeof(double));
    follower_command(in, s->params, out);
    double ms = ((sim + t_vehicle) - stamp) * 1000, v[11];             /* int((sim + law_t - stamp) * 1000) */
    if (!(ms > -1.0 && ms < 4294967296.0)) return 1;                   /* what Python's path refuses */
    v[0] = (double)(long long)ms;
    v[1] = s->seq;
    v[2] = 0.0;                                                         /* type_mask */
    memcpy(v + 3, out + 28, 7 * sizeof(double));                        /* q NED<-FRD, body rates FRD */
    v[10] = py_min(py_max(out[0] / s->max_thrust_n, 0.0), 1.0);
    int64_t t1 = follower_clock_ns();
    int sent = send_attitude_target(s->link, v);
    if (sent == -1) return 1;
    s->cost_out_ns += follower_clock_ns() - t1;
    s->cost_law_ns += t1 - t0;
    memcpy(s->cmd, out, sizeof s->cmd);
    memcpy(s->e1, out + 10, sizeof s->e1);
    memcpy(s->jerk, out + 19, sizeof s->jerk);
    memcpy(s->snap, out + 22, sizeof s->snap);
    memcpy(s->ref, out + 25, sizeof s->ref);
    s->has_cmd = s->has_err = s->has_ref = 1;
    s->law_t = t_vehicle;
    s->latency_s = t_vehicle - L[15];
    s->leader_stamp = L[15];
    s->latency_ms[s->n_latency++] = s->latency_s * 1000.0;
    s->commands++;
    s->setpoints++;
    if (sent > 0) s->seq = (s->seq + 1) % 256;
    return 0;
}

/* Every follower of a batch: slots[i] flies leaders[LEADER_SIZE * which[i]]; codes[i] its result
 * (follower_command_one's). Returns how many Python must serve. */
int follower_commands(FollowerSlot **slots, const double *leaders, const int32_t *which, int n, double now,
                      int32_t *codes) {
    int left = 0;
    for (int i = 0; i < n; i++) {
        codes[i] = follower_command_one(slots[i], leaders + LEADER_SIZE * which[i], now);
        left += codes[i];
    }
    return left;
}

#endif
