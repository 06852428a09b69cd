/* Reading the datagrams of MAVLink 2 frames an agent receives at 100 Hz (a vehicle's tick of
 * telemetry: ODOMETRY and HIGHRES_IMU) in C, for fleet/live/agent/telemetry_kernel.py.
 *
 * It knows no message: the caller passes each kind's msgid, CRC_EXTRA, payload size and the byte
 * offsets and types of the fields it wants, taken from pymavlink's own tables. It does what
 * flightlink/fastframe.py does, frame by frame: the STX, an unsigned frame (incompat flags 0), the
 * length against the datagram and the payload size, the X.25 CRC with CRC_EXTRA, the payload
 * zero-extended as MAVLink 2 truncates trailing zeros. A datagram that is not wholly such frames
 * is refused whole (-1) and the caller parses it with pymavlink, which drops and counts what is
 * bad, as before (tests/unit/test_telemetry_frames.py checks both readers on good and bad input).
 *
 * own_state is fleet/live/agent/estimate.py's from_telemetry on the values read: the agent's
 * own state from ODOMETRY and the specific force, bit for bit (tests/unit/test_telemetry_frames.py).
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "../../../../sitl/native/frames.h"
#include "../../../../sitl/native/mavlink_frame.h"

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "MAVLink payloads are little-endian: on this host the Python reader serves"
#endif

#define MAX_FIELDS 16

typedef struct {
    int32_t msgid, crc_extra, size, n_fields;
    int32_t offset[MAX_FIELDS];
    int32_t type[MAX_FIELDS];        /* 0: float32, 1: uint64, 2: uint8 */
} Kind;

/* The frames of data[0..len): per frame a row of `stride` doubles in out: kind index, sysid, compid,
 * start and end of the frame in data, then the kind's fields. Returns the number of frames, or -1
 * unless the datagram is 1..max_frames good frames of the given kinds. */
int read_frames(const uint8_t *data, int len, const Kind *kinds, int n_kinds, double *out, int max_frames,
                int stride) {
    int at = 0, count = 0;
    uint8_t payload[MAVLINK_MAX_PAYLOAD];
    while (at < len) {
        if (len - at < MAVLINK_HEADER_LEN + 2 || data[at] != MAVLINK_STX_V2 || data[at + 2] != 0) return -1;
        int plen = data[at + 1], end = at + MAVLINK_HEADER_LEN + plen;
        if (end + 2 > len) return -1;
        int32_t msgid = data[at + 7] | data[at + 8] << 8 | data[at + 9] << 16;
        const Kind *k = 0;
        int which = 0;
        for (; which < n_kinds; which++)
            if (kinds[which].msgid == msgid) { k = kinds + which; break; }
        if (k == 0 || plen > k->size || count == max_frames) return -1;
        uint8_t extra = (uint8_t)k->crc_extra;
        uint16_t crc = crc_x25(&extra, 1, crc_x25(data + at + 1, MAVLINK_HEADER_LEN - 1 + plen, 0xFFFF));
        if (crc != (data[end] | data[end + 1] << 8)) return -1;
        memset(payload, 0, (size_t)k->size);
        memcpy(payload, data + at + MAVLINK_HEADER_LEN, (size_t)plen);
        double *row = out + (long)count * stride;
        row[0] = which; row[1] = data[at + 5]; row[2] = data[at + 6]; row[3] = at; row[4] = end + 2;
        for (int f = 0; f < k->n_fields; f++) {
            const uint8_t *p = payload + k->offset[f];
            if (k->type[f] == 0) { float v; memcpy(&v, p, 4); row[5 + f] = v; }
            else if (k->type[f] == 1) {          /* a double holds it exactly up to 2^53 (285 years of us) */
                uint64_t v; memcpy(&v, p, 8);
                if (v > (1ULL << 53)) return -1;
                row[5 + f] = (double)v;
            }
            else { row[5 + f] = p[0]; }
        }
        count++;
        at = end + 2;
    }
    return count > 0 ? count : -1;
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
