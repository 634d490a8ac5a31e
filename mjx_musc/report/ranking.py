"""Ties in the comparison's rankings: which methods share a rank.

Two methods tie when

* their commands are identical (:func:`identical_commands`), whatever their means;
* they are adjacent in the order of mean ``E`` and their means print the same to the
  table's precision; or
* they are adjacent in that order and the 95 % Student-t interval of their paired
  difference ``E_a − E_b`` over the same teachings includes 0 (the data do not tell them
  apart; :func:`mjx_musc.report.stats.paired_ci_includes_zero`).

Ties are transitive (a chain of ties is one group, ranked by its best member). Rankings
then read ``ALL ≈ W-HS > …`` (:func:`mjx_musc.report.tables.ranking`).
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence

import numpy as np

from mjx_musc.protocol import compensation


def identical_commands(methods: Sequence[compensation.Method],
                       terms: compensation.CompensationTerms, valid: np.ndarray
                       ) -> list[set[frozenset[str]]]:
  """Pairs of muscle-based methods whose reproduction commands are identical.

  Two methods command the same ``l_ref + Δl`` on every teaching when each term that one
  adds and the other does not is exactly zero on every kept teaching (e.g. without the
  limiter ``Δl_e = 0``: ALL = W-HS, W-ES = W-S, W-E = NONE).

  Args:
    methods: the ``M`` methods.
    terms: compensation terms, leaves ``(L, N, T, ...)``.
    valid: ``(L, N)`` teachings kept.

  Returns:
    One set of ``{name_a, name_b}`` pairs per limiter setting.
  """
  out = []
  for li in range(valid.shape[0]):
    zero = {t: not np.any(np.asarray(terms.term(t))[li, valid[li]])
            for t in compensation.TERMS}
    pairs = set()
    for i, a in enumerate(methods):
      for b in methods[i + 1:]:
        # Methods with other references (ALL, ALL-O, ALL-T) differ even with equal terms.
        # Two -O or two -T methods are judged on the paper's terms: the only one that can
        # be zero is Δl_e (the -T methods' own; for -O, Δl_e,data = 0 on every teaching
        # means the limiter never engaged, so neither did it in the lighter unpushed
        # original, Δl_e,orig = 0).
        if (not (a.joint_based or b.joint_based) and a.reference == b.reference
            and all(zero[t] for t in a.terms ^ b.terms)):
          pairs.add(frozenset((a.name, b.name)))
    out.append(pairs)
  return out


def mean_order(means: Mapping[str, float]) -> list[str]:
  """The names from smallest to largest mean, NaN last (the order ties are read in)."""
  return sorted(means, key=lambda k: (np.isnan(means[k]), means[k]))


def tie_ranks(means: Mapping[str, float], identical: Collection[frozenset[str]] = (), *,
              decimals: int = 3, indistinct: Collection[frozenset[str]] = ()
              ) -> dict[str, int]:
  """Rank 1 = smallest mean; tied methods share the rank of the best of them.

  Methods tie when their commands are identical (``identical``, whatever rounding did to
  their means), or when they are adjacent in the order (:func:`mean_order`) and either
  their means print the same to ``decimals`` (the table's precision) or the pair is in
  ``indistinct`` (pairs whose paired difference's CI includes 0; pairs that are not
  adjacent are ignored). Ties are transitive (groups). A NaN mean ranks last.
  """
  order = mean_order(means)
  group = {name: {name} for name in order}

  def join(a: str, b: str) -> None:
    merged = group[a] | group[b]
    for name in merged:
      group[name] = merged

  for pair in identical:
    a, b = tuple(pair)
    if a in group and b in group:
      join(a, b)
  for prev, name in zip(order, order[1:]):
    if not np.isfinite(means[name]):
      continue
    if (f"{means[prev]:.{decimals}f}" == f"{means[name]:.{decimals}f}"
        or frozenset((prev, name)) in indistinct):
      join(prev, name)
  ranks: dict[str, int] = {}
  best = lambda g: min(order.index(n) for n in g)
  groups = sorted({frozenset(g) for g in group.values()}, key=best)
  rank = 1
  for g in groups:
    for name in g:
      ranks[name] = rank
    rank += len(g)
  return ranks
