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

/* CPython's float ** float (float_pow) for finite operands: x ** 0 and 1 ** y are 1, 0 ** y is 0
 * (or 0 itself for odd integer y), a negative base is raised by its absolute value and negated
 * for odd integer y (NaN for a fractional y: Python has no real value there), else pow */
static inline double py_pow(double x, double y) {
    volatile double e = y;              /* CPython calls pow: no folding pow(x, 2.0) into x * x */
    if (y == 0.0) return 1.0;
    int odd = fmod(fabs(y), 2.0) == 1.0, negate = 0;
    if (x == 0.0) return y < 0.0 ? NAN : (odd ? x : 0.0);
    if (x < 0.0) {
        if (y != floor(y)) return NAN;
        negate = odd;
        x = -x;
    }
    if (x == 1.0) return negate ? -1.0 : 1.0;
    double r = pow(x, e);
    return negate ? -r : r;
}

#endif
