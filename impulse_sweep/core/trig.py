"""A branch-free sin/cos pair that the compiler can vectorize across lanes.

libm's sin and cos are opaque calls, so a loop over cases that calls them stays scalar. This
pair uses fdlibm's kernel polynomials (__kernel_sin, __kernel_cos, |error| < 1 ulp on
[-pi/4, pi/4]) after a two-term Cody-Waite reduction by pi/2, exact to about 1e-16 for the
|x| < 1e5 rad a joint angle can reach before a case counts as diverged. Every operation is a
plain IEEE one, so a lane gives the same bits whether the loop runs vectorized or not.
"""

import numpy as np

from .jit import jit

_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
_TWO_OVER_PI = 6.36619772367581382433e-01
_PIO2_HI = 1.57079632673412561417e00  # first 33 bits of pi/2
_PIO2_LO = 6.07710050650619224932e-11  # pi/2 - _PIO2_HI


@jit
def sincos(x):
    """(sin x, cos x) for finite x; NaN in, NaN out."""
    n = np.floor(x * _TWO_OVER_PI + 0.5)
    r = (x - n * _PIO2_HI) - n * _PIO2_LO
    z = r * r
    s = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    c = 1.0 - 0.5 * z + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    quadrant = n - 4.0 * np.floor(n * 0.25)  # 0, 1, 2 or 3
    odd = quadrant == 1.0 or quadrant == 3.0
    sin = c if odd else s
    cos = s if odd else c
    sin = -sin if quadrant >= 2.0 else sin
    cos = -cos if quadrant == 1.0 or quadrant == 2.0 else cos
    return sin, cos
