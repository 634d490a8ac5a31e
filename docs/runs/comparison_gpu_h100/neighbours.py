"""What docs/results.md ("GPU run") quotes beyond E_table.csv and E_paired.csv: the paired
differences of neighbours in the order of means, and the OLS fits of E on each teaching's
magnitude D (limiter off), from the run's per-teaching E.

``E_per_teaching.npz`` is ``E_per_teaching.csv`` of the run (6.6 MB, not committed) as
arrays: ``E_deg (L, N, M)``, ``deviation_deg (L, N)``, ``methods``, ``limiter``.

  python docs/runs/comparison_gpu_h100/neighbours.py     # from the project root: neighbours.json
"""
from __future__ import annotations

import json
import pathlib

import numpy as np

from mjx_musc.report.stats import linear_fit, mean_ci

HERE = pathlib.Path(__file__).parent
#: The neighbour pairs results.md quotes, per limiter setting: (better, worse).
PAIRS = {"off": [("ALL", "W-HE"), ("W-HE", "THETA"), ("THETA", "W-ES"), ("W-ES", "NONE"),
                 ("W-H", "W-S")],
         "on": [("ALL", "W-ES"), ("W-ES", "W-HE"), ("W-HE", "THETA"), ("THETA", "W-E"),
                ("W-E", "W-HS"), ("W-HS", "W-H"), ("W-H", "W-S"), ("W-S", "NONE")]}


def main() -> None:
  with np.load(HERE / "E_per_teaching.npz", allow_pickle=False) as z:
    E, dev = z["E_deg"].astype(np.float64), z["deviation_deg"].astype(np.float64)
    methods, limiter = [str(m) for m in z["methods"]], [str(x) for x in z["limiter"]]
  col = methods.index
  out: dict = {"neighbours": {}, "deviation_fit_off": {}}
  for lim, pairs in PAIRS.items():
    li = limiter.index(lim)
    for a, b in pairs:
      m, _, lo, hi = mean_ci(E[li, :, col(b)] - E[li, :, col(a)])
      out["neighbours"][f"{lim}: {b} - {a}"] = [round(m, 4), round(lo, 4), round(hi, 4)]
  off = limiter.index("off")
  for m in ("ALL", "THETA", "W-H", "W-S"):
    f = linear_fit(dev[off], E[off, :, col(m)])
    out["deviation_fit_off"][m] = {"a": round(f["a"], 4), "a_ci95": [round(v, 4) for v in f["a_ci95"]],
                                   "b": round(f["b"], 4), "b_ci95": [round(v, 4) for v in f["b_ci95"]]}
  fa, ft = out["deviation_fit_off"]["ALL"], out["deviation_fit_off"]["THETA"]
  out["all_theta_cross_deg"] = round((ft["a"] - fa["a"]) / (fa["b"] - ft["b"]), 3)
  out["share_D_over_3_deg"] = round(float((dev[off] > 3).mean()), 4)
  (HERE / "neighbours.json").write_text(json.dumps(out, indent=1) + "\n")
  print(json.dumps(out, indent=1))


if __name__ == "__main__":
  main()
