"""results.md's table "The mixture's network trained 8 epochs more": per condition and limiter
setting, the methods' mean E and LEARNED's after 6 epochs (``../heldout``) and after 14
(here), the paired difference 14 − 6 epochs over the same 32 teachings (Student-t 95 % CI)
and the goal E_LEARNED ≤ 1.05 × min(E_ALL, E_NONE, E_ALL-O) (or within 0.15° of it).

  python docs/runs/learned_mixture_cpu/heldout_continued/against_6_epochs.py   # from the project root
"""
from __future__ import annotations

import csv
import json
import pathlib

import numpy as np

from mjx_musc.report.stats import mean_ci

HERE = pathlib.Path(__file__).parent
BEFORE = HERE.parent / "heldout"
CONDITIONS = ["heldout", "zero_force", "force_scale_2", "soft_k", "short_pushes", "other_motion",
              "force_scale_3", "k_25", "friction_10", "friction_40"]


def _learned(run: pathlib.Path) -> dict[tuple[str, int], float]:
  with open(run / "E_per_teaching.csv") as f:
    return {(r["limiter"], int(r["teaching"])): float(r["E_deg"])
            for r in csv.DictReader(f) if r["method"] == "LEARNED"}


def main() -> None:
  before = json.loads((BEFORE / "summary.json").read_text())
  after = json.loads((HERE / "summary.json").read_text())
  print("| condition | limiter | ALL | ALL-O | NONE | LEARNED, 6 epochs | LEARNED, 14 epochs "
        "| 14 − 6 epochs, paired [95 % CI] | LEARNED (14) ≤ 1.05 × best |")
  print("|---|---|---|---|---|---|---|---|---|")
  for c in CONDITIONS:
    e6, e14 = _learned(BEFORE / c), _learned(HERE / c)
    for lim in ("off", "on"):
      x, y = before[lim][c], after[lim][c]
      ks = sorted(k for k in e6 if k[0] == lim and k in e14)
      m, _, lo, hi = mean_ci(np.array([e14[k] - e6[k] for k in ks]))
      goal = y["goal"]  # experiments/beyond.py's verdict (its rule, not repeated here)
      print(f"| {c} | {lim} | {y['E_ALL']:.3f} | {y['E_ALL_O']:.3f} | {y['E_NONE']:.3f} | "
            f"{x['E_LEARNED']:.3f} | **{y['E_LEARNED']:.3f}** | {m:+.3f} [{lo:+.3f}, {hi:+.3f}] | "
            f"{'yes' if goal['met'] else 'no'} ({goal['ratio_to_best']:.2f} × {goal['best_reference']}) |")


if __name__ == "__main__":
  main()
