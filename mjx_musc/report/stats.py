"""The statistics of the experiments' tables: intervals of means, paired bootstrap ratios,
straight-line fits.

The lowest layer of the tables (NumPy and SciPy only): :mod:`mjx_musc.runners.comparison`,
:mod:`mjx_musc.report.tables` and :mod:`mjx_musc.report.tasks` import from here, never the reverse.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.stats
from numpy.typing import ArrayLike


def mean_ci(x: ArrayLike, level: float = 0.95) -> tuple[float, float, float, float]:
  """``(mean, std, ci_low, ci_high)`` of a sample: Student-t interval of the mean.

  ``std`` is the sample standard deviation (``ddof = 1``); with one value ``std`` and
  the interval are NaN (undefined).
  """
  x = np.asarray(x, np.float64)
  m = float(x.mean())
  if x.size < 2:
    return m, float("nan"), float("nan"), float("nan")
  sd = float(x.std(ddof=1))
  half = float(scipy.stats.t.ppf(0.5 + level / 2, x.size - 1)) * sd / np.sqrt(x.size)
  return m, sd, float(m - half), float(m + half)


def paired_ci_includes_zero(a: ArrayLike, b: ArrayLike, level: float = 0.95) -> bool:
  """Whether the Student-t interval (:func:`mean_ci`) of the paired difference ``a − b``
  (``(N,)`` each, the same teachings) includes 0: the two are not told apart.

  False where the interval is undefined (fewer than two pairs, or NaN values).
  """
  _, _, lo, hi = mean_ci(np.asarray(a, np.float64) - np.asarray(b, np.float64), level)
  return bool(lo <= 0.0 <= hi)  # NaN compares False


#: Resample rows per block of the bootstrap's count matrix (``rows × N`` float64 values):
#: bounds its memory to ~32 MB whatever ``N`` (a sweep table can hold 65 536 teachings).
BOOTSTRAP_BLOCK_VALUES = 2 ** 22


def bootstrap_sums(cols: np.ndarray, *, n_resamples: int = 2000, seed: int = 0) -> np.ndarray:
  """Sums of every column over the same bootstrap resamples of the rows.

  Resample ``b`` draws ``N`` rows with replacement (the ``n_resamples × N`` index matrix
  of ``numpy.random.default_rng(seed).integers(0, N, (n_resamples, N))``, the draws
  :func:`paired_ratio_ci` has always used) and sums each column over the drawn rows. All
  resamples and columns at once: the draws become a count matrix ``C`` (``C[b, i]`` = how
  often resample ``b`` drew row ``i``; one ``bincount`` per block) and the sums are the
  product ``C @ cols`` — one matrix product instead of a ``(B, N)`` gather and mean per
  column. Bitwise-equal columns are summed once and shared, so they get bitwise-equal sums
  whatever order the BLAS adds in (a method's ratio to itself stays exactly 1).

  Args:
    cols: ``(N, K)`` finite values.
    n_resamples: ``B``.
    seed: seed of the resampled indices.

  Returns:
    ``(B, K)`` float64 sums (divide by ``N`` for the resampled means).
  """
  cols = np.asarray(cols, np.float64)
  n = cols.shape[0]
  idx = np.random.default_rng(seed).integers(0, n, size=(n_resamples, n))  # (B, N)
  uniq, inverse = np.unique(cols, axis=1, return_inverse=True)  # (N, U), (K,)
  sums = np.empty((n_resamples, uniq.shape[1]))
  step = max(1, BOOTSTRAP_BLOCK_VALUES // max(n, 1))
  for a in range(0, n_resamples, step):
    block = idx[a:a + step]  # (b, N)
    flat = (block + n * np.arange(block.shape[0])[:, None]).ravel()
    counts = np.bincount(flat, minlength=block.size).reshape(block.shape)  # (b, N)
    sums[a:a + step] = counts.astype(np.float64) @ uniq
  return sums[:, np.asarray(inverse).reshape(-1)]


def paired_ratio_cis(E: ArrayLike, refs: Sequence[int], *, n_resamples: int = 2000,
                     seed: int = 0, level: float = 0.95) -> dict[int, tuple[np.ndarray,
                                                                            np.ndarray]]:
  """:func:`paired_ratio_ci` of every column of ``E`` against each reference column, from
  one set of resamples (:func:`bootstrap_sums`: the same drawn teachings for every method
  and reference, as ``paired_ratio_ci`` draws them for a seed and ``N``).

  Args:
    E: ``(N, K)`` per-teaching values of ``K`` methods.
    refs: indices of the reference columns.
    n_resamples, seed, level: as :func:`paired_ratio_ci`.

  Returns:
    ``{ref: (lo (K,), hi (K,))}``; NaN where :func:`paired_ratio_ci` gives NaN (fewer than
    two teachings, a non-finite value anywhere in ``E``, or a resample whose reference mean
    is not positive).
  """
  X = np.asarray(E, np.float64)
  if X.ndim != 2:
    raise ValueError(f"paired_ratio_cis: E must be (N, K), got {X.shape}")
  nan = lambda: (np.full(X.shape[1], np.nan), np.full(X.shape[1], np.nan))
  if X.shape[0] < 2 or not np.isfinite(X).all():
    return {r: nan() for r in refs}
  sums = bootstrap_sums(X, n_resamples=n_resamples, seed=seed)  # (B, K)
  q = [(1 - level) / 2, (1 + level) / 2]
  out = {}
  for r in refs:
    den = sums[:, r]
    if not (den > 0).all():
      out[r] = nan()
      continue
    # The ratio of sums over the same N drawn teachings = the ratio of their means.
    lo, hi = np.quantile(sums / den[:, None], q, axis=0)
    out[r] = (lo, hi)
  return out


def paired_ratio_ci(E_m: ArrayLike, E_ref: ArrayLike, *, n_resamples: int = 2000,
                    seed: int = 0, level: float = 0.95) -> tuple[Any, Any]:
  """Paired bootstrap percentile interval of ``mean(E_m) / mean(E_ref)``.

  Each resample draws ``N`` teachings with replacement and takes the ratio of the means
  over the *same* drawn teachings for numerator and denominator (paired: the spread
  between teachings, shared by every method, cancels). The ``n_resamples × N`` index
  matrix comes from ``numpy.random.default_rng(seed)``, so a seed gives the same
  teachings for every method of a table with the same ``N``, and the same interval on
  every run. A method against itself gives exactly ``[1, 1]``. Computed by
  :func:`bootstrap_sums` (all resamples and columns in one matrix product); the ratios
  equal a per-resample gather-and-mean's to ~1e-16 relative (another summation order).

  Args:
    E_m: ``(N,)`` or ``(N, K)`` per-teaching values of one method (or ``K`` methods).
    E_ref: ``(N,)`` the reference's values on the same teachings.
    n_resamples: bootstrap resamples (2 000 for a 95 % interval).
    seed: seed of the resampled indices.
    level: coverage of the percentile interval.

  Returns:
    ``(lo, hi)``: floats for ``(N,)``, ``(K,)`` arrays for ``(N, K)``. NaN with fewer
    than two teachings, non-finite values, or a resample whose reference mean is not
    positive (the ratio is unbounded there).
  """
  x = np.asarray(E_m, np.float64)
  y = np.asarray(E_ref, np.float64)
  if y.ndim != 1 or x.ndim not in (1, 2) or x.shape[0] != y.shape[0]:
    raise ValueError(f"paired_ratio_ci: E_m (N,) or (N, K) and E_ref (N,) on the same "
                     f"teachings, got {x.shape} and {y.shape}")
  cols = x.reshape(len(y), -1)  # (N, K)
  k = cols.shape[1]
  # The reference as one more column: its sums come from the same product (and a column
  # equal to it shares them, bitwise).
  lo, hi = paired_ratio_cis(np.concatenate([cols, y[:, None]], 1), [k],
                            n_resamples=n_resamples, seed=seed, level=level)[k]
  lo, hi = lo[:k], hi[:k]
  return (float(lo[0]), float(hi[0])) if x.ndim == 1 else (lo, hi)


def linear_fit(x: ArrayLike, y: ArrayLike, *, level: float = 0.95) -> dict[str, Any]:
  """Ordinary least squares ``y = a + b·x`` with Student-t intervals (``n − 2`` degrees
  of freedom) of intercept and slope.

  Args:
    x, y: ``(n,)`` finite values.

  Returns:
    ``{"a", "a_ci95": [lo, hi], "b", "b_ci95": [lo, hi], "n", "r2"}``: NaN where
    undefined (fewer than two points or constant ``x``; the intervals need three
    points; ``r2`` needs ``y`` not constant).
  """
  x = np.asarray(x, np.float64)
  y = np.asarray(y, np.float64)
  nan = float("nan")
  res: dict[str, Any] = {"a": nan, "a_ci95": [nan, nan], "b": nan, "b_ci95": [nan, nan],
                         "n": int(x.size), "r2": nan}
  if x.size < 2:
    return res
  xm, ym = float(x.mean()), float(y.mean())
  sxx = float(np.sum((x - xm) ** 2))
  if sxx <= 0:
    return res
  b = float(np.sum((x - xm) * (y - ym))) / sxx
  a = ym - b * xm
  sse = float(np.sum((y - a - b * x) ** 2))
  sst = float(np.sum((y - ym) ** 2))
  res.update(a=a, b=b, r2=1.0 - sse / sst if sst > 0 else nan)
  if x.size > 2:
    t = float(scipy.stats.t.ppf(0.5 + level / 2, x.size - 2))
    s2 = sse / (x.size - 2)
    se_b = float(np.sqrt(s2 / sxx))
    se_a = float(np.sqrt(s2 * (1.0 / x.size + xm ** 2 / sxx)))
    res.update(a_ci95=[a - t * se_a, a + t * se_a], b_ci95=[b - t * se_b, b + t * se_b])
  return res
