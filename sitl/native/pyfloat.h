/* Python's float semantics in C, for kernels that reproduce the Python reference bit for bit. */
#ifndef STT_PYFLOAT_H
#define STT_PYFLOAT_H
#include <math.h>

#define TWO_PI 6.283185307179586
#define PI 3.141592653589793

static inline double wrap_pi(double a) {
    /* (a + pi) % 2pi - pi with Python's float % (the sign of the divisor) */
    double x = a + PI, r = fmod(x, TWO_PI);
    if (r != 0.0) { if (r < 0.0) r += TWO_PI; } else { r = 0.0; }
    return r - PI;
}

/* Python's max(a, b) and min(a, b): the first argument unless the second is strictly beyond it */
static inline double py_max(double a, double b) { return b > a ? b : a; }
static inline double py_min(double a, double b) { return b < a ? b : a; }

#endif
