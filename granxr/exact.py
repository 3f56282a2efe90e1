"""Order-independent (correctly rounded) reductions for quantities that feed back into a run.

numpy's sums follow the CPU's SIMD width (pairwise blocks, several accumulators), so the same
array can sum to results one ulp apart on machines with different instruction sets; in chaotic
dynamics such an ulp grows into a different trajectory.  Wherever a sum sets a state (momentum
and energy bookkeeping of initial states and escape releases) it is computed here instead:
:func:`math.fsum` is exactly rounded, hence a function of the set of values alone -- the same on
every machine and for any order of the particles.

``xsum(a)`` -> float, sum of every element; ``xsum(a, axis=0)`` for (N, D) -> (D,) float64;
``mean_square(v)`` -> <|v_i|^2> over the rows of v (N, D); ``xdot2(v)`` -> |v|^2 of a
2-vector; ``solve3(A, b)`` -> x of a 3 x 3 system by Cramer's rule in
Python floats (no LAPACK kernel choice).
"""

from __future__ import annotations

import math

import numpy as np


def xsum(a, axis: int | None = None):
    """Exactly rounded sum of ``a`` (all elements, or along axis 0 of a 2-D array)."""
    a = np.asarray(a, dtype=np.float64)
    if axis is None:
        return math.fsum(a.ravel().tolist())
    if axis != 0 or a.ndim != 2:
        raise ValueError("xsum: axis=None, or axis=0 of a 2-D array")
    return np.array([math.fsum(col) for col in a.T.tolist()])


def mean_square(v) -> float:
    """<|v_i|^2> over the rows of v (N, D): exactly rounded sum of squares, divided by N."""
    v = np.asarray(v, dtype=np.float64)
    return xsum(v * v) / v.shape[0]


def xdot2(v) -> float:
    """|v|^2 of a 2-vector (two products and one addition, always in this order)."""
    x, y = float(v[0]), float(v[1])
    return x * x + y * y


def solve3(A, b) -> np.ndarray:
    """Solution of the 3 x 3 system A x = b (Cramer's rule, Python floats)."""
    (a, bb, c), (d, e, f), (g, h, i) = [[float(x) for x in row] for row in A]
    r0, r1, r2 = (float(x) for x in b)

    def det(m00, m01, m02, m10, m11, m12, m20, m21, m22):
        return m00 * (m11 * m22 - m12 * m21) - m01 * (m10 * m22 - m12 * m20) + m02 * (m10 * m21 - m11 * m20)

    D = det(a, bb, c, d, e, f, g, h, i)
    if D == 0.0:
        raise np.linalg.LinAlgError("singular 3 x 3 system")
    return np.array([det(r0, bb, c, r1, e, f, r2, h, i) / D,
                     det(a, r0, c, d, r1, f, g, r2, i) / D,
                     det(a, bb, r0, d, e, r1, g, h, r2) / D])
