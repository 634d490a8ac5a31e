"""results.md's table "Three times the training teachings": per condition and limiter setting,
the methods' mean E and LEARNED's after 14 epochs on 4 teachings per condition and after 4
more on 12 (``heldout_more``), the paired difference over the same 32 teachings (Student-t
95 % CI), the goal E_LEARNED ≤ 1.05 × min(E_ALL, E_NONE, E_ALL-O) (or within 0.15° of it), and
both networks' share of the ALL − ORACLE gap on the ORACLE's 12 teachings of ``heldout``
(each run's own ORACLE: it starts from the best method, LEARNED included).

The 14-epoch network's E come from ``heldout_continued_same_machine`` (made on the machine
that made ``heldout_more``, no ORACLE): ``heldout_continued``, made on another 2-core machine
two days earlier by the same code and config, has other teachings wherever the limiter or a
soft body amplifies the last bits in which the two machines' XLA programs round (ALL up to
3.8° apart on one teaching; the comment line after each condition says how far). Its ORACLE
rows, the only ones for that network, are that machine's.

  python docs/runs/learned_mixture_cpu/heldout_more_against_14_epochs.py   # from the project root
"""
from __future__ import annotations

import csv
import json
import pathlib

import numpy as np

from mjx_musc.report.stats import mean_ci

HERE = pathlib.Path(__file__).parent
BEFORE, AFTER = HERE / "heldout_continued_same_machine", HERE / "heldout_more"
OTHER_MACHINE = HERE / "heldout_continued"
CONDITIONS = ["heldout", "zero_force", "force_scale_2", "soft_k", "short_pushes", "other_motion",
              "force_scale_3", "k_25", "friction_10", "friction_40"]


def _per_teaching(run: pathlib.Path, method: str) -> dict[tuple[str, int], float]:
  with open(run / "E_per_teaching.csv") as f:
    return {(r["limiter"], int(r["teaching"])): float(r["E_deg"])
            for r in csv.DictReader(f) if r["method"] == method}


def _machine_shift(c: str, method: str, lim: str) -> str:
  """How far ``method``'s E at condition ``c`` moved between the two machines' runs of the
  same teachings: the largest per-teaching and the mean's change (deg)."""
  here, there = _per_teaching(BEFORE / c, method), _per_teaching(OTHER_MACHINE / c, method)
  ks = [k for k in here if k[0] == lim and k in there]
  worst = max(abs(here[k] - there[k]) for k in ks)
  mean = abs(np.mean([here[k] for k in ks]) - np.mean([there[k] for k in ks]))
  return f"{method} {lim} max {worst:.3g}, mean {mean:.3g}"


def main() -> None:
  before = json.loads((BEFORE / "summary.json").read_text())
  after = json.loads((AFTER / "summary.json").read_text())
  print("| condition | limiter | ALL | ALL-O | NONE | LEARNED, 4 per condition | LEARNED, 12 per "
        "condition | 12 − 4, paired [95 % CI] | LEARNED (12) ≤ 1.05 × best |")
  print("|---|---|---|---|---|---|---|---|---|")
  for c in CONDITIONS:
    e4, e12 = _per_teaching(BEFORE / c, "LEARNED"), _per_teaching(AFTER / c, "LEARNED")
    a4, a12 = _per_teaching(BEFORE / c, "ALL"), _per_teaching(AFTER / c, "ALL")
    same = max(abs(a4[k] - a12[k]) for k in a4 if k in a12)
    for lim in ("off", "on"):
      x, y = before[lim][c], after[lim][c]
      ks = sorted(k for k in e4 if k[0] == lim and k in e12)
      m, _, lo, hi = mean_ci(np.array([e12[k] - e4[k] for k in ks]))
      goal = y["goal"]  # experiments/beyond.py's verdict (its rule, not repeated here)
      print(f"| {c} | {lim} | {y['E_ALL']:.3f} | {y['E_ALL_O']:.3f} | {y['E_NONE']:.3f} | "
            f"{x['E_LEARNED']:.3f} | **{y['E_LEARNED']:.3f}** | {m:+.3f} [{lo:+.3f}, {hi:+.3f}] | "
            f"{'yes' if goal['met'] else 'no'} ({goal['ratio_to_best']:.2f} × {goal['best_reference']}) |")
    print(f"<!-- {c}: ALL per teaching differs by at most {same:.2e} deg between the two runs "
          f"paired here; from heldout_continued's (the other machine): "
          + "; ".join(_machine_shift(c, m, lim) for m in ("ALL", "NONE") for lim in ("off", "on"))
          + " -->")
  print("\n| limiter | training teachings per condition | ORACLE | ALL | LEARNED | LEARNED − "
        "ORACLE [95 % CI] | share of ALL − ORACLE closed |")
  print("|---|---|---|---|---|---|---|")
  for lim in ("off", "on"):
    for label, run in (("4 (other machine)", json.loads((OTHER_MACHINE / "summary.json")
                                                       .read_text())), ("12", after)):
      o = run[lim]["oracle"]
      d = o["paired_vs_ORACLE"]["LEARNED"]
      print(f"| {lim} | {label} | {o['E_ORACLE']:.3f} | {o['E_ALL']:.3f} | {o['E_LEARNED']:.3f} | "
            f"{d['mean_deg']:+.3f} [{d['ci95_low_deg']:+.3f}, {d['ci95_high_deg']:+.3f}] | "
            f"{o['LEARNED_share_of_ALL_ORACLE_gap_closed']:.2f} |")


if __name__ == "__main__":
  main()
