"""Minimum-snap coefficients in closed form (Richter, Bry & Roy 2013), linear in the segments.

Each segment is a degree-7 polynomial fixed by its end states (position, velocity,
acceleration, jerk at both ends). With positions pinned at every waypoint and the end states at
rest, the free variables are the velocity, acceleration and jerk at the interior knots; the
snap integral is a quadratic form in them with a block-tridiagonal (banded) Hessian, since a
segment couples only its two knots. One banded Cholesky solve gives them, for all three axes
at once. Optimality then makes derivatives 4 to 6 continuous too (the Euler-Lagrange
conditions of the unconstrained problem), which the tests check.

Per segment of duration T, in normalised time s = tau / T, the polynomial a(s) = A^-1 (S d),
with d the end states in physical units, S = diag(T^j) scaling derivative j, and A the constant
8 x 8 map from coefficients to end states at s = 0 and 1. The cost is T^-7 d' S K S d with the
constant K = A^-T Q A^-1, Q the snap Gram matrix on [0, 1].
"""

from __future__ import annotations

from functools import lru_cache
from math import factorial

import numpy as np

N = 8  # coefficients per segment
ORDERS = np.array([0, 1, 2, 3, 0, 1, 2, 3])  # derivative order of each end-state entry


@lru_cache(maxsize=1)
def _pbsv():
    """LAPACK's banded symmetric positive-definite solver, looked up on first use."""
    from scipy.linalg import get_lapack_funcs

    return get_lapack_funcs("pbsv", dtype=np.float64)


@lru_cache(maxsize=1)
def _constants() -> tuple[np.ndarray, np.ndarray]:
    """(A^-1, K): end states -> normalised coefficients, and the normalised cost matrix."""
    a = np.zeros((N, N))
    for row, (order, s) in enumerate([(j, 0.0) for j in range(4)] + [(j, 1.0) for j in range(4)]):
        for k in range(order, N):
            a[row, k] = factorial(k) / factorial(k - order) * s ** (k - order)
    q = np.zeros((N, N))
    for k in range(4, N):
        for m in range(4, N):
            ck = factorial(k) / factorial(k - 4)
            cm = factorial(m) / factorial(m - 4)
            q[k, m] = ck * cm / (k + m - 7)
    a_inv = np.linalg.inv(a)
    return a_inv, a_inv.T @ q @ a_inv


def segment_cost_matrices(durations: np.ndarray) -> np.ndarray:
    """(M, 8, 8) matrices W_i with snap cost_i = d_i' W_i d_i (d_i: end states, physical units)."""
    _, k = _constants()
    return k[None] * _powers(np.asarray(durations, dtype=float), -1)[:, _COST_EXPONENTS]


_COST_EXPONENTS = 7 - (ORDERS[:, None] + ORDERS[None, :])
"""W_i's entry (r, c) scales as T_i^-e, e = 7 - order_r - order_c: 1 to 7."""


def _powers(durations: np.ndarray, sign: int) -> np.ndarray:
    """(M, 8): T_i^(sign k) for k = 0..7, by repeated products, not ``**``: a power per entry
    made the cost matrices a fifth of a time allocation's evaluation (city: 310 segments)."""
    base = durations if sign > 0 else 1.0 / durations
    table = np.empty((len(durations), N))
    table[:, 0] = 1.0
    for k in range(1, N):
        table[:, k] = table[:, k - 1] * base
    return table


BANDS = 6
"""Upper bandwidth 5 plus the diagonal: a knot's 3 x 3 block and its right neighbour's."""


@lru_cache(maxsize=128)
def _band_layout(m: int) -> tuple[np.ndarray, ...]:
    """Where the Hessian blocks go in the upper banded storage, for m segments: (row, column,
    source index) for the within-knot blocks (upper triangle) and the knot-to-next-knot blocks.
    Entry (r, c) of the Hessian sits at ab[BANDS - 1 + r - c, c]."""
    knots = np.arange(m - 1)
    d_rows, d_cols, d_src = [], [], []
    for i in range(3):
        for j in range(i, 3):
            d_rows.append(np.full(m - 1, BANDS - 1 - (j - i)))
            d_cols.append(knots * 3 + j)
            d_src.append(knots * 9 + i * 3 + j)
    o_rows, o_cols, o_src = [], [], []
    pairs = np.arange(m - 2)
    for i in range(3):
        for j in range(3):
            o_rows.append(np.full(m - 2, BANDS - 1 - (3 + j - i)))
            o_cols.append(pairs * 3 + 3 + j)
            o_src.append(pairs * 9 + i * 3 + j)
    return tuple(np.concatenate(a).astype(np.int64) if a else np.zeros(0, np.int64)
                 for a in (d_rows, d_cols, d_src, o_rows, o_cols, o_src))


def solve_end_states(waypoints: np.ndarray, durations: np.ndarray) -> np.ndarray:
    """End states D (M + 1, 4, 3): derivative 0-3 at every knot per axis, minimising snap."""
    waypoints = np.asarray(waypoints, dtype=float)
    m = len(durations)
    states = np.zeros((m + 1, 4, 3))
    states[:, 0, :] = waypoints
    if m == 1:
        return states
    w = segment_cost_matrices(durations)
    # Unknowns: derivatives 1-3 at interior knots 1..m-1, ordered knot-major, 3 per knot.
    n = 3 * (m - 1)
    # Hessian blocks: knot k's own block gets W_{k-1}[4:,4:] + W_k[:4,:4] (rows/cols 1-3);
    # knots k and k+1 couple through W_k[:4, 4:].
    diag = w[:-1, 5:8, 5:8] + w[1:, 1:4, 1:4]  # (m-1, 3, 3) for knots 1..m-1
    off = w[1:-1, 1:4, 5:8]  # (m-2, 3, 3): knot k (rows) with knot k+1 (cols), k = 1..m-2
    ab = np.zeros((BANDS, n))
    d_rows, d_cols, d_src, o_rows, o_cols, o_src = _band_layout(m)
    ab[d_rows, d_cols] = diag.reshape(-1)[d_src]
    ab[o_rows, o_cols] = off.reshape(-1)[o_src]
    bands = BANDS
    # Right-hand side: minus the coupling of the unknowns to the pinned positions.
    x = waypoints
    # (knot, derivative 1-3, axis): previous knot's, own and next knot's positions.
    rhs = -(w[:-1, 5:8, 0, None] * x[:-2, None, :]
            + (w[:-1, 5:8, 4] + w[1:, 1:4, 0])[:, :, None] * x[1:-1, None, :]
            + w[1:, 1:4, 4, None] * x[2:, None, :])
    # Symmetric Jacobi scaling: the cost scales as T^-7, so with very uneven segment times the
    # raw Hessian's entries span dozens of orders of magnitude and Cholesky can lose definiteness.
    scale = 1.0 / np.sqrt(ab[-1])
    for row in range(bands - 1):
        offset = bands - 1 - row
        ab[row, offset:] *= scale[offset:] * scale[:-offset]
    ab[-1] = 1.0
    # LAPACK's banded Cholesky solve directly (scipy's solveh_banded wraps the same dpbsv).
    _, solution, info = _pbsv()(ab, scale[:, None] * rhs.reshape(n, 3), lower=0)
    if info != 0:
        raise np.linalg.LinAlgError(f"minimum snap: banded Cholesky failed (dpbsv info {info})")
    free = scale[:, None] * solution
    states[1:-1, 1:4, :] = free.reshape(m - 1, 3, 3)
    return states


def coefficients(states: np.ndarray, durations: np.ndarray) -> np.ndarray:
    """(M, 3, 8) ascending coefficients in local time from the end states."""
    t = np.asarray(durations, dtype=float)
    return np.swapaxes(_normalised(states, t), 1, 2) * _powers(t, -1)[:, None, :]


def _snap_factor() -> np.ndarray:
    """R with R'R = Q (the snap Gram matrix on [0, 1]), so that a cost is a sum of squares."""
    q = np.zeros((N, N))
    for k in range(4, N):
        for m in range(4, N):
            q[k, m] = (factorial(k) / factorial(k - 4)) * (factorial(m) / factorial(m - 4)) / (k + m - 7)
    r = np.zeros((N, N))
    r[4:, 4:] = np.linalg.cholesky(q[4:, 4:]).T
    return r


_R = _snap_factor()


def _normalised(states: np.ndarray, durations: np.ndarray) -> np.ndarray:
    """Normalised coefficients (M, 8, 3) of each segment."""
    a_inv, _ = _constants()
    scale = _powers(np.asarray(durations, dtype=float), 1).T[ORDERS]
    return np.moveaxis(_times_ends(a_inv, _ends(states), scale), 0, 1)


def _ends(states: np.ndarray) -> np.ndarray:
    """(8, M, 3): each segment's end states, its start knot's then its end knot's, entry-major."""
    knots = np.moveaxis(states, 1, 0)  # (4, M + 1, 3)
    return np.concatenate([knots[:, :-1], knots[:, 1:]])


def _times_ends(matrix: np.ndarray, ends: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """(R, M, 3): ``matrix`` (R, 8) times each segment's end states scaled by ``scale`` (8, M),
    as one matrix product over all the segments (a batched matmul of 8 x 8 blocks was 3x
    slower at M = 300)."""
    return (matrix @ (ends * scale[:, :, None]).reshape(N, -1)).reshape(len(matrix), -1, 3)


@lru_cache(maxsize=1)
def _snap_map() -> np.ndarray:
    """(4, 8): R A^-1 without R's zero rows: scaled end states -> the snap cost's square roots."""
    a_inv, _ = _constants()
    return (_R @ a_inv)[4:]


def snap_cost(states: np.ndarray, durations: np.ndarray) -> float:
    """Integral of squared snap, summed over the three axes: sum_i T_i^-7 |R a_i|^2, a sum of
    squares of well-scaled normalised coefficients (never negative, no cancellation)."""
    return snap_cost_and_gradient(states, durations, gradient=False)[0]


def _cost_of_normalised(normalised: np.ndarray, durations: np.ndarray) -> float:
    ra = _R @ normalised
    return float((durations**-7 * (ra**2).sum(axis=(1, 2))).sum())


def snap_cost_gradient(states: np.ndarray, durations: np.ndarray) -> np.ndarray:
    """d(optimal snap cost)/dT_i (``snap_cost_and_gradient``)."""
    return snap_cost_and_gradient(states, durations)[1]


def snap_cost_and_gradient(states: np.ndarray, durations: np.ndarray,
                           gradient: bool = True) -> tuple[float, np.ndarray | None]:
    """The snap cost and, if asked, d(optimal snap cost)/dT_i, sharing their work (a time
    allocation asks for both at every evaluation). By the envelope theorem the optimal free end
    states do not move the cost to first order, so only each segment's own dependence on T_i
    counts: d/dT [T^-7 |R a(T)|^2] = -7 T^-8 |R a|^2 + 2 T^-7 (R a).(R a'), where a(T) =
    A^-1 (S(T) d) and a' = A^-1 (S'(T) d), S'(T) = diag(j T^(j-1)). Arrays are laid out
    entry-major, (8, M, 3), so that each product is one matrix product without copies."""
    t = np.asarray(durations, dtype=float)
    ends = _ends(states)
    up = _powers(t, 1).T  # (8, M): T^k
    ra = _times_ends(_snap_map(), ends, up[ORDERS])  # (4, M, 3)
    squares = (ra**2).sum(axis=(0, 2))
    t_7 = _powers(t, -1)[:, 7]
    cost = float((t_7 * squares).sum())
    if not gradient:
        return cost, None
    rate = ORDERS[:, None] * up[np.maximum(ORDERS - 1, 0)]  # d(T^j)/dT = j T^(j-1)
    rda = _times_ends(_snap_map(), ends, rate)
    return cost, t_7 * (2.0 * (ra * rda).sum(axis=(0, 2)) - 7.0 * squares / t)


def minimum_snap(waypoints: np.ndarray, durations: np.ndarray) -> tuple[np.ndarray, float]:
    """Coefficients (M, 3, 8) and snap cost of the minimum-snap trajectory, rest to rest."""
    durations = np.asarray(durations, dtype=float)
    if len(waypoints) != len(durations) + 1:
        raise ValueError(f"{len(waypoints)} waypoints need {len(waypoints) - 1} durations")
    if np.any(durations <= 0):
        raise ValueError("segment durations must be > 0")
    states = solve_end_states(waypoints, durations)
    normalised = _normalised(states, durations)  # once, for both the coefficients and the cost
    coeffs = np.swapaxes(normalised, 1, 2) * _powers(durations, -1)[:, None, :]
    return coeffs, _cost_of_normalised(normalised, durations)
