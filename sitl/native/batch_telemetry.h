/* A batch member's 100 Hz telemetry to its agent (ODOMETRY and HIGHRES_IMU on the API link) framed
 * and sent from the batch step itself (vehicle_fast_batch), for sitl/batch_links.py: what
 * VehicleMavlink.send_due does on a tick when only those streams are due, without a Python call.
 *
 * The Python side hands a member's API streams over (push) when both have the same rate and phase
 * (Scheduler k / hz) and the link is unsigned, with the instant anything else is due (other_due:
 * another stream of either link, a text or a parameter burst). Here, on a step whose time reaches
 * k / hz but not other_due: Scheduler.due's advance of k (a stall resumes from now), the frames of
 * telemetry_frames.h with the link's seq, time_usec = round(t * 1e6), one sendto to the partner
 * (UdpLink.send_datagram: tx_messages, or tx_errors when it fails). Before Python looks at the
 * member again it takes k, seq and the counts back (pull). Any other case raises EV_DUE and Python
 * sends it all, as before. The datagrams are the Python path's byte for byte, on the same steps
 * (tests/unit/test_sitl_loop_batch.py). */
#ifndef STT_BATCH_TELEMETRY_H
#define STT_BATCH_TELEMETRY_H
#include <math.h>
#include <stdint.h>

#include "telemetry_frames.h"
#include "udp_batch.h"

#define BATCH_FRAMES_BYTES (8 * 267)

typedef struct {
    const FrameKind *kinds;         /* the due streams in the scheduler's order (fast_telemetry.table_for) */
    const double *constants;        /* Vehicle.telemetry_constants */
    int32_t on, n_kinds, fd, seq, sysid, compid, port, pad;
    uint32_t ip;                    /* the partner, host order */
    int32_t pad2;
    int64_t k;                      /* Scheduler._k of both streams: the next is due at k / hz */
    double hz, other_due;
    int64_t sent_frames, failed_frames, datagrams, last_t_us;   /* since the last pull */
} MemberTelemetry;

/* Scheduler.due's next k after a tick at t (sitl/streams.py), with its double arithmetic. */
static int64_t next_phase(int64_t k, double hz, double t) {
    k += 1;
    if ((double)k / hz <= t - 1.0 / hz) {
        k = (int64_t)ceil(t * hz - 1e-9);
        if ((double)k / hz <= t) k += 1;
    }
    return k;
}

/* 1 when the member's due streams were framed and sent (or the send failed, as Python's would),
 * 0 when Python's path must send them (a value struct.pack would refuse). */
static int member_telemetry(MemberTelemetry *m, const double *io, double t) {
    uint8_t out[BATCH_FRAMES_BYTES];
    double spec[4];
    double t_us = nearbyint(t * 1e6);               /* snapshot.py time_usec: int(round(t * 1e6)) */
    spec[0] = t_us; spec[1] = m->seq; spec[2] = m->sysid; spec[3] = m->compid;
    int size = telemetry_frames(io, io + 32, m->constants, m->kinds, m->n_kinds, spec, out);
    if (size <= 0) return 0;
    m->k = next_phase(m->k, m->hz, t);
    m->seq = (m->seq + m->n_kinds) % 256;
    m->last_t_us = (int64_t)t_us;
    if (udp_send(m->fd, out, (size_t)size, m->ip, m->port) < 0) m->failed_frames += m->n_kinds;
    else m->sent_frames += m->n_kinds;
    m->datagrams += 1;
    return 1;
}

#endif
