"""Small numerical steps every estimate takes several times, without numpy's per-call overhead.

Each returns the value of the numpy call it names (the same LAPACK routine, the same order of
operations where that decides the last bits); the trust family's outputs depend on them.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

# np.linalg's LAPACK routines (the same values: dsyevd for eigvalsh, dgesv for solve and inv)
# called through scipy's direct bindings: np.linalg's argument handling costs 5-6 us a call, the
# 3x3 solve itself 1 us, and an estimate takes eight of them (dgelsd for lstsq: 18 -> 7 us)


def eigvalsh(a: np.ndarray) -> np.ndarray:
    """np.linalg.eigvalsh(a) of a small finite symmetric matrix (its lower triangle), ascending."""
    w, _, info = lapack.dsyevd(a, compute_v=0, lower=1)
    if info:
        raise np.linalg.LinAlgError("Eigenvalues did not converge")
    return w


EPS = float(np.finfo(float).eps)  # np.finfo() costs microseconds a call


def lstsq(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """np.linalg.lstsq(a, b, rcond=None)[0] of a tall (m >= n) system: the same dgelsd call."""
    return lstsq_rank(a, b)[0]


def lstsq_rank(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, int]:
    """(np.linalg.lstsq(a, b, rcond=None)[0], its rank) of a tall (m >= n) system: the same dgelsd call."""
    m, n = a.shape
    if m < n:
        x, _, rank, _ = np.linalg.lstsq(a, b, rcond=None)
        return x, int(rank)
    rcond = EPS * m
    rhs = b if b.ndim == 2 else b[:, None]
    work, iwork, _ = lapack.dgelsd_lwork(m, n, rhs.shape[1], rcond)
    x, _, rank, info = lapack.dgelsd(a, rhs, int(work), iwork, rcond)
    if info:
        raise np.linalg.LinAlgError("SVD did not converge in Linear Least Squares")
    return (x[:n] if b.ndim == 2 else x[:n, 0]), int(rank)


def median(a: np.ndarray) -> float:
    """np.median of a 1-D array, the same value, without its overhead (it is called on every circle)."""
    k = a.size // 2
    if a.size % 2:
        return float(np.partition(a, k)[k])
    p = np.partition(a, (k - 1, k))
    return float((p[k - 1] + p[k]) / 2.0)


def row_medians(a: np.ndarray) -> np.ndarray:
    """np.median(a, axis=1), the same values, without its overhead (the fit's profile takes several)."""
    k = a.shape[1] // 2
    if a.shape[1] % 2:
        return np.partition(a, k, axis=1)[:, k]
    p = np.partition(a, (k - 1, k), axis=1)
    return (p[:, k - 1] + p[:, k]) / 2.0


def percentile(a: np.ndarray, q: float) -> float:
    """np.percentile(a, q) of a 1-D array (its linear method): the same value, without its overhead."""
    idx = (a.size - 1) * (q / 100.0)
    lo = int(idx)  # idx >= 0: floor
    frac = idx - lo
    if frac == 0.0:
        return float(np.partition(a, lo)[lo])
    p = np.partition(a, (lo, lo + 1))
    below, above = float(p[lo]), float(p[lo + 1])
    diff = above - below
    return above - diff * (1.0 - frac) if frac >= 0.5 else below + diff * frac  # numpy's _lerp


LAG_BLOCK = 32  # the autocorrelation's lags a block at a time (each block twice the last) ...
FFT_SAMPLES = 1024  # ... up to this many samples, and all lags at once by FFT above


def correlation_time(r: np.ndarray) -> tuple[float, float]:
    """(integrated autocorrelation time tau in samples, lag-1 autocorrelation) of residuals in time order.

    tau = 1 + 2 sum_k acf(k), summed up to the first non-positive lag (Geyer's initial positive
    sequence, simplified); 1 for independent errors. Capped at n / 10. The lags come a block at
    a time (`_lags_to_first_nonpositive`): white residuals stop within the first block of
    LAG_BLOCK, a misfit's within a few tens of lags or at the cap, so only those lags are
    computed, not all n of them. Each lag is its own dot product, so the blocks' sizes change
    no value; 32 lags at once cover the cap of a 300-sample fit (LS's systematic residuals) in
    one call.
    """
    n = r.size
    d = r - r.sum() / n  # r.mean()'s value, without its overhead
    var = float(d @ d)
    if n < 4 or var == 0.0:
        return 1.0, 0.0
    if n <= FFT_SAMPLES:
        tau, lag1 = _lags_to_first_nonpositive(d, var, n / 10.0)
        return min(max(tau, 1.0), n / 10.0), lag1
    f = np.fft.rfft(d, 2 * n)
    full = np.fft.irfft(f * np.conj(f))[:n]
    lags = full[1:] / full[0]
    first = np.flatnonzero(lags <= 0.0)
    stop = int(first[0]) if first.size else lags.size
    tau = 1.0 + 2.0 * float(sum(lags[:stop].tolist()))  # in lag order, as a Python sum adds
    return min(max(tau, 1.0), n / 10.0), float(lags[0])


def _lags_to_first_nonpositive(d: np.ndarray, var: float, cap: float) -> tuple[float, float]:
    """(1 + 2 sum of the lags before the first non-positive one, lag-1 autocorrelation) of centred residuals.

    The sum runs over positive lags only, so it only grows: once it reaches `cap` (the caller's
    n / 10), tau is the cap whatever the later lags, and they are not computed.
    """
    n = d.size
    padded = np.concatenate((d, np.zeros(n)))  # lag k's sum is d times padded[k : k + n]
    total, lag1, k0, size = 0.0, float("nan"), 1, LAG_BLOCK
    while k0 < n:
        k1 = min(k0 + size, n)
        block = (np.correlate(padded[k0 : k1 + n - 1], d, mode="valid") / var).tolist()
        if k0 == 1:
            lag1 = block[0]
        for v in block:  # in lag order, as a Python sum adds
            if v <= 0.0:
                return 1.0 + 2.0 * total, lag1
            total += v
        if 1.0 + 2.0 * total >= cap:
            break
        k0, size = k1, 2 * size
    return 1.0 + 2.0 * total, lag1
