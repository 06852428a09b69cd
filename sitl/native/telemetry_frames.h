/* A vehicle's 100 Hz telemetry frames (ODOMETRY, HIGHRES_IMU: what agents fly on) packed in C from
 * the kernel's telemetry values (telemetry_values.h), for sitl/mav/fast_telemetry.py.
 *
 * It knows no message: per kind the caller passes msgid, CRC_EXTRA, the payload size, the payload
 * with every constant field in place (packed by sitl/mav/telemetry.py's own encoder) and, per
 * variable field, its byte offset, its type and which value goes there. The bytes are the Python
 * path's (fastpack.py), bit for bit (tests/unit/test_telemetry_kernel.py). */
#ifndef STT_TELEMETRY_FRAMES_H
#define STT_TELEMETRY_FRAMES_H
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "mavlink_frame.h"
#include "telemetry_values.h"

#define FRAME_FIELDS 24
#define VALUE_TIME_USEC TELEMETRY_LEN      /* value index of time_usec, after the telemetry values */

typedef struct {
    int32_t msgid, crc_extra, size, n_fields;
    int32_t offset[FRAME_FIELDS];
    int32_t type[FRAME_FIELDS];             /* 0: float32, 1: uint64 */
    int32_t value[FRAME_FIELDS];            /* index into the telemetry values, or VALUE_TIME_USEC */
    uint8_t payload[MAVLINK_MAX_PAYLOAD];   /* the constant fields in place */
} FrameKind;

/* spec: [0] time_usec, [1] seq of the first frame, [2] sysid, [3] compid. The frames of kinds[0..n)
 * into out, consecutive seq; their total length, or -1 for the Python path: a value Python's
 * struct.pack refuses (a finite double beyond float32's range) or none from telemetry_values. */
static int telemetry_frames(const double *x, const double *acc, const double *tp, const FrameKind *kinds, int n,
                            const double *spec, uint8_t *out) {
    double v[TELEMETRY_LEN + 1];
    if (!telemetry_values(x, acc, tp, v)) return -1;
    v[VALUE_TIME_USEC] = spec[0];
    int at = 0, seq = (int)spec[1];
    uint8_t payload[MAVLINK_MAX_PAYLOAD];
    for (int k = 0; k < n; k++) {
        const FrameKind *kind = kinds + k;
        memcpy(payload, kind->payload, (size_t)kind->size);
        for (int f = 0; f < kind->n_fields; f++) {
            double d = v[kind->value[f]];
            if (kind->type[f] == 0) {
                if (mavlink_pack_float(payload + kind->offset[f], d) < 0) return -1;
            } else {
                uint64_t u = (uint64_t)d;
                memcpy(payload + kind->offset[f], &u, 8);
            }
        }
        at += mavlink2_frame(out + at, payload, kind->size, (seq + k) & 0xFF, (int)spec[2], (int)spec[3],
                             kind->msgid, kind->crc_extra);
    }
    return at;
}

#endif
