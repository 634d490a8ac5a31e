"""Tables of the comparison and the sweep: the ``E`` table with CIs, paired differences,
the teaching magnitude ``D`` and ``E`` against it, and their text/Markdown formatting.

``E`` is the paper's reproduction error (§IV-B), mean over keyframes of
``‖θ_data − θ_rep‖₂`` (degrees; :func:`mjx_musc.protocol.compensation.reproduction_error`);
rows are method × limiter setting over the valid teachings.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from mjx_musc.errors import ConfigError
from mjx_musc.report.ranking import mean_order, tie_ranks
from mjx_musc.report.stats import linear_fit, mean_ci, paired_ci_includes_zero, paired_ratio_cis


LIMITER_LABELS = {False: "off", True: "on"}


def e_table(E: np.ndarray, methods: Sequence[str], limiter: Sequence[bool], valid: np.ndarray,
            *, empty_ok: bool = False, identical: Sequence[set[frozenset[str]]] | None = None,
            n_resamples: int = 2000, seed: int = 0) -> list[dict[str, Any]]:
  """Rows of the ``E`` table, one per limiter setting × method.

  Args:
    E: ``(L, N, M)`` reproduction errors, degrees.
    methods: ``M`` method names.
    limiter: ``L`` limiter settings.
    valid: ``(L, N)`` teachings kept (finite in every method).
    empty_ok: a limiter setting without any valid teaching gives rows with ``n = 0`` and
      NaN statistics (a sweep point that failed) instead of an error.
    identical: per limiter setting, pairs of methods with identical commands
      (:func:`identical_commands`): tied whatever their means.
    n_resamples, seed: of the paired bootstrap of the ratios
      (:func:`mjx_musc.report.stats.paired_ratio_cis`, the intervals of
      :func:`~mjx_musc.report.stats.paired_ratio_ci`; the same resampled teachings for
      every method and reference).

  Returns:
    Rows with ``limiter, method, n, mean_deg, std_deg, ci95_low_deg, ci95_high_deg,
    median_deg, rank`` and, when NONE / THETA are compared, ``ratio_to_NONE,
    ratio_none_lo, ratio_none_hi, ratio_to_THETA, ratio_theta_lo, ratio_theta_hi``: the
    ratio of the means and its paired bootstrap 95 % interval over the kept teachings.
    ``rank``: 1 = smallest mean within the limiter setting; ties share a rank
    (:func:`tie_ranks`: identical commands, means equal to 3 decimals, or adjacent
    methods whose paired difference's Student-t 95 % CI includes 0, as in
    :func:`paired_table`).
  """
  rows = []
  methods = list(methods)
  for li, on in enumerate(limiter):
    keep = valid[li]
    X = np.asarray(E[li, keep], np.float64)  # (n, M)
    if X.shape[0] == 0 and not empty_ok:
      raise ConfigError("no finite teaching left to tabulate")
    means = {}
    block = []
    for mi, name in enumerate(methods):
      x = X[:, mi]
      nan = float("nan")
      m, sd, lo, hi = mean_ci(x) if x.size else (nan, nan, nan, nan)
      means[name] = m
      block.append({"limiter": LIMITER_LABELS[bool(on)], "method": name, "n": int(x.size),
                    "mean_deg": m, "std_deg": sd, "ci95_low_deg": lo, "ci95_high_deg": hi,
                    "median_deg": float(np.median(x)) if x.size else nan})
    # Adjacent methods (in the order of means) whose paired difference is not resolved.
    order = mean_order(means)
    indistinct = {frozenset((a, b)) for a, b in zip(order, order[1:])
                  if paired_ci_includes_zero(X[:, methods.index(a)], X[:, methods.index(b)])}
    ranks = tie_ranks(means, identical[li] if identical is not None else set(),
                      indistinct=indistinct)
    # Both references from one set of resampled sums (the same drawn teachings for every
    # method and reference: the intervals paired_ratio_ci gives, without redrawing).
    refs = [ref for ref in ("NONE", "THETA") if ref in means]
    by_col = paired_ratio_cis(X, [methods.index(ref) for ref in refs],
                              n_resamples=n_resamples, seed=seed)
    cis = {ref: by_col[methods.index(ref)] for ref in refs}
    for mi, r in enumerate(block):
      r["rank"] = ranks[r["method"]]
      for ref, (lo, hi) in cis.items():
        r[f"ratio_to_{ref}"] = r["mean_deg"] / means[ref] if means[ref] > 0 else float("nan")
        r[f"ratio_{ref.lower()}_lo"] = float(lo[mi])
        r[f"ratio_{ref.lower()}_hi"] = float(hi[mi])
    rows += block
  return rows


def paired_table(E: np.ndarray, methods: Sequence[str], limiter: Sequence[bool],
                 valid: np.ndarray, *, reference: str = "ALL") -> list[dict[str, Any]]:
  """Paired differences ``E_method − E_reference`` over the same teachings.

  Every method reproduces the same teachings (with the same reproduction noise), so the
  per-teaching difference removes the spread between teachings that dominates the
  independent CIs of :func:`e_table`.

  Returns:
    Rows with ``limiter, method, n, mean_diff_deg, ci95_low_deg, ci95_high_deg`` (Student
    t) and ``reference_better_fraction`` (share of teachings where the reference's E is
    smaller).
  """
  if reference not in methods:
    return []
  ref = list(methods).index(reference)
  rows = []
  for li, on in enumerate(limiter):
    keep = valid[li]
    for mi, name in enumerate(methods):
      if mi == ref:
        continue
      d = E[li, keep, mi] - E[li, keep, ref]
      m, _, lo, hi = mean_ci(d)
      rows.append({"limiter": LIMITER_LABELS[bool(on)], "method": name,
                   "reference": reference, "n": int(d.size), "mean_diff_deg": m,
                   "ci95_low_deg": lo, "ci95_high_deg": hi,
                   "reference_better_fraction": float(np.mean(d > 0))})
  return rows


def mean_posture_gap_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
  """``mean_t ‖a_t − b_t‖₂`` over the keyframe axis (``-2``), degrees — ``E``'s metric.

  Args:
    a, b: ``(..., T, n_joints)`` rad, broadcastable.
  """
  diff = np.asarray(a, np.float64) - np.asarray(b, np.float64)
  return np.rad2deg(np.linalg.norm(diff, axis=-1)).mean(-1)


def error_sources(theta_data: np.ndarray, theta_est: np.ndarray, original_theta: np.ndarray,
                  theta_ref: np.ndarray, theta_rep_theta: np.ndarray | None = None
                  ) -> dict[str, np.ndarray]:
  """What a comparison's errors are made of, in ``E``'s metric (degrees):

  * ``est_data_deg`` ``(..., L, N)``: EST on the teaching's own data,
    ``mean_t ‖θ_est − θ_data‖`` (every keyframe of the teaching, pushed or not);
  * ``ctrl_miss_deg`` ``(..., L)``: the original motion's CTRL miss,
    ``mean_t ‖θ_orig − θ_ref‖``;
  * ``theta_ctrl_deg`` ``(..., L, N)`` (with ``theta_rep_theta``): THETA's CTRL part,
    ``mean_t ‖θ_rep,THETA − θ_est‖`` — how far THETA's reproduction lands from the posture
    it was commanded to (its EST part is ``est_data_deg``; ``E_THETA`` is at most their
    sum).

  Args:
    theta_data, theta_est: ``(..., L, N, T, n_joints)`` rad.
    original_theta: ``(..., L, T, n_joints)`` rad; theta_ref: ``(T, n_joints)`` rad.
    theta_rep_theta: ``(..., L, N, T, n_joints)`` THETA's reproductions, rad, or ``None``.
  """
  out = {"est_data_deg": mean_posture_gap_deg(theta_est, theta_data),
         "ctrl_miss_deg": mean_posture_gap_deg(original_theta, theta_ref)}
  if theta_rep_theta is not None:
    out["theta_ctrl_deg"] = mean_posture_gap_deg(theta_rep_theta, theta_est)
  return out


def deviation_deg(theta_data: np.ndarray, original_theta: np.ndarray) -> np.ndarray:
  """The teaching's magnitude ``D``: mean over keyframes of ``‖θ_data − θ_orig‖₂``, deg.

  Args:
    theta_data: ``(..., L, N, T, n_joints)`` the teachings, rad (a sweep: ``P`` first).
    original_theta: ``(..., L, T, n_joints)`` the original motion (same limiter setting),
      rad.

  Returns:
    ``(..., L, N)`` degrees.
  """
  diff = (np.asarray(theta_data, np.float64)
          - np.asarray(original_theta, np.float64)[..., None, :, :])
  return np.rad2deg(np.linalg.norm(diff, axis=-1)).mean(-1)


def deviation_fits(E: np.ndarray, D: np.ndarray, methods: Sequence[str],
                   limiter: Sequence[bool], valid: np.ndarray) -> dict[str, dict[str, Any]]:
  """Per limiter setting and method, ``E = a + b·D`` over the kept teachings: ordinary
  least squares with Student-t 95 % intervals of ``a`` and ``b``
  (:func:`mjx_musc.report.stats.linear_fit`).

  Args:
    E: ``(L, N, M)`` degrees; D: ``(L, N)`` degrees (:func:`deviation_deg`).
    valid: ``(L, N)`` teachings kept.

  Returns:
    ``{limiter label: {method: {"a", "a_ci95", "b", "b_ci95", "n", "r2"}}}``.
  """
  return {LIMITER_LABELS[bool(on)]: {name: linear_fit(D[li, valid[li]], E[li, valid[li], mi])
                                     for mi, name in enumerate(methods)}
          for li, on in enumerate(limiter)}


def ratio_cell(r: Mapping[str, Any], ref: str) -> str:
  """``0.70 [0.62, 0.80]``: a row's ratio to ``ref`` with its bootstrap CI (``—`` where
  ``ref`` was not compared; the bare ratio where the CI is undefined)."""
  if f"ratio_to_{ref}" not in r:
    return "—"
  lo, hi = r.get(f"ratio_{ref.lower()}_lo", np.nan), r.get(f"ratio_{ref.lower()}_hi", np.nan)
  ci = f" [{lo:.2f}, {hi:.2f}]" if np.isfinite(lo) and np.isfinite(hi) else ""
  return f"{r[f'ratio_to_{ref}']:.2f}{ci}"


def format_table(rows: Sequence[Mapping[str, Any]], *, markdown: bool = False) -> str:
  """The ``E`` table as aligned text (terminal) or a Markdown table: mean, median, std,
  95 % CI, rank, and the ratios to NONE and THETA with their paired bootstrap CIs."""
  head = ["limiter", "method", "n", "E mean °", "median °", "std °", "95% CI °", "rank",
          "/NONE [95% CI]", "/THETA [95% CI]"]

  def cells(r: Mapping[str, Any]) -> list[str]:
    return [r["limiter"], r["method"], str(r["n"]), f"{r['mean_deg']:.3f}",
            f"{r['median_deg']:.3f}", f"{r['std_deg']:.3f}",
            f"[{r['ci95_low_deg']:.3f}, {r['ci95_high_deg']:.3f}]", str(r["rank"]),
            ratio_cell(r, "NONE"), ratio_cell(r, "THETA")]

  body = [cells(r) for r in rows]
  if markdown:
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    return "\n".join(lines + ["| " + " | ".join(c) + " |" for c in body]) + "\n"
  widths = [max(len(h), *(len(c[i]) for c in body)) for i, h in enumerate(head)]
  fmt = lambda c: "  ".join(v.rjust(w) if i >= 2 else v.ljust(w)
                            for i, (v, w) in enumerate(zip(c, widths)))
  return "\n".join([fmt(head)] + [fmt(c) for c in body]) + "\n"


def ranking(rows: Sequence[Mapping[str, Any]], limiter: str) -> str:
  """``A > B > …`` from most to least accurate (the paper's notation); methods that share
  a rank (:func:`tie_ranks`: identical commands, means equal to the table's precision, or
  adjacent methods whose paired difference's 95 % CI includes 0) are joined by ``≈``,
  e.g. ``ALL ≈ W-HS > W-S > …``."""
  block = sorted((r for r in rows if r["limiter"] == limiter),
                 key=lambda r: (r["rank"], np.isnan(r["mean_deg"]), r["mean_deg"]))
  # Members of a group share its rank and stand together (groups are ranked by their best).
  out = block[0]["method"] if block else ""
  for prev, r in zip(block, block[1:]):
    out += (" ≈ " if r["rank"] == prev["rank"] else " > ") + r["method"]
  return out


def sweep_table(E: np.ndarray, valid: np.ndarray, methods: Sequence[str],
                limiter: Sequence[bool], points: Sequence[Mapping[str, float]],
                counts: Sequence[int],
                identical: Sequence[Sequence[set[frozenset[str]]]] | None = None
                ) -> list[dict[str, Any]]:
  """The tidy long-format table: one row per point × number of teachings × limiter ×
  method.

  Args:
    E: ``(P, L, N, M)`` reproduction errors, degrees.
    valid: ``(P, L, N)`` teachings kept.
    methods, limiter: names and settings of the ``M`` and ``L`` axes.
    points: ``P`` dicts of axis values.
    counts: numbers of teachings ``n``: statistics over the first ``n``.
    identical: per point and limiter setting, the pairs of methods with identical
      commands over the point's kept teachings
      (:func:`mjx_musc.report.ranking.identical_commands`; then identical on every prefix too).

  Returns:
    Rows ``point, <axis keys...>, n_teachings`` and the columns of
    :func:`e_table` (``limiter, method, n, mean_deg, std_deg,
    ci95_low_deg, ci95_high_deg, median_deg, rank, ratio_to_NONE, ratio_none_lo,
    ratio_none_hi, ratio_to_THETA, ratio_theta_lo, ratio_theta_hi``; ``n``: the
    teachings left after non-finite ones are dropped; ``rank`` with the comparison's
    tie rule).
  """
  rows = []
  for p, values in enumerate(points):
    for n in counts:
      block = e_table(E[p][:, :n], methods, limiter, valid[p][:, :n], empty_ok=True,
                      identical=None if identical is None else identical[p])
      rows += [{"point": p, **values, "n_teachings": n, **r} for r in block]
  return rows
