"""The ORACLE at 256 teachings per limiter setting on one GPU, as far as the device time went:
28 of its 30 Adam steps (four calls of one session, 2026-12-22; `call*.log`), so the best
iterate was never re-measured by the methods' rollout program as a completed run does
(`oracle.oracle_reproduction`). What this reports is the descent's own E: the best of its
28 iterates by the differentiated program (`descent.npz`: `loss_deg (512, 30)` per row and
step, NaN for the two steps not taken; `best_deg (512,)`), rows limiter off (0–255) then on
(256–511), against the methods' E of the same call (`E_per_teaching.csv`, call 4, whose
teachings agreed with the descent's saved ones within 1e-3 rad on every row).

Step 0's loss is the start method's E by the descent's program; its difference to the
start method's E by the methods' program (the same teaching) is the two programs' rounding
gap, reported here because the completed ORACLE would use the second.

  python docs/runs/oracle256_gpu_h100/oracle_partial.py   # from the project root: oracle_partial.json, .md
"""
from __future__ import annotations

import csv
import json
import pathlib

import numpy as np

from mjx_musc.report.stats import mean_ci, paired_ratio_ci

HERE = pathlib.Path(__file__).parent
LIMITER = ("off", "on")


def _methods_e() -> tuple[list[str], np.ndarray]:
  """``(methods, E (2, 256, M))`` from the run's per-teaching table."""
  rows = list(csv.DictReader(open(HERE / "E_per_teaching.csv")))
  methods = list(dict.fromkeys(r["method"] for r in rows))
  n = 1 + max(int(r["teaching"]) for r in rows)
  E = np.full((2, n, len(methods)), np.nan)
  for r in rows:
    E[LIMITER.index(r["limiter"]), int(r["teaching"]), methods.index(r["method"])] = float(r["E_deg"])
  return methods, E


def _ci(x: np.ndarray) -> list[float]:
  m, _, lo, hi = mean_ci(x)
  return [round(m, 4), round(lo, 4), round(hi, 4)]


def main() -> None:
  methods, E = _methods_e()
  with np.load(HERE / "descent.npz", allow_pickle=False) as z:
    loss, best, done = z["loss_deg"].astype(np.float64), z["best_deg"].astype(np.float64), int(z["done"][0])
  n = E.shape[1]
  out: dict = {"steps_done": done, "steps": int(loss.shape[1]), "n_teachings": n, "limiter": {}}
  md = ["| limiter | n | best method | ALL | ORACLE (descent's E, step ≤ 28) | ALL − ORACLE [95 % CI] "
        "| ORACLE / ALL [95 % CI] | share of ALL's E that is the method | mean E per step 0 / 5 / 10 / 20 / 27 |",
        "|---|---|---|---|---|---|---|---|---|"]
  for li, lim in enumerate(LIMITER):
    e = E[li]  # (n, M)
    o = best[li * n:(li + 1) * n]
    ls = loss[li * n:(li + 1) * n]
    start = np.nanargmin(e, axis=1)
    e_start = e[np.arange(n), start]
    gap0 = ls[:, 0] - e_start  # the two programs' rounding on the start's E
    e_all = e[:, methods.index("ALL")]
    means = {m: float(e[:, k].mean()) for k, m in enumerate(methods)}
    best_method = min(means, key=means.get)
    lo_r, hi_r = paired_ratio_ci(o, e_all)
    diff = _ci(e_all - o)
    per_step = [round(float(np.mean(ls[:, s])), 4) for s in (0, 5, 10, 20, done - 1)]
    out["limiter"][lim] = {
        "methods_mean_deg": {m: round(v, 4) for m, v in means.items()},
        "best_method": best_method,
        "oracle_mean_deg": round(float(o.mean()), 4),
        "ALL_minus_ORACLE": diff,
        "ORACLE_over_ALL": [round(float(o.mean() / e_all.mean()), 4), round(float(lo_r), 4),
                            round(float(hi_r), 4)],
        "share_of_ALL_that_is_the_method": round(float(1 - o.mean() / e_all.mean()), 4),
        "teachings_where_oracle_below_best_method": int(np.sum(o < e.min(axis=1))),
        "start_method_counts": {methods[k]: int(c) for k, c in zip(*np.unique(start, return_counts=True))},
        "step0_minus_start_E_deg": {"mean": round(float(gap0.mean()), 5),
                                    "max_abs": round(float(np.abs(gap0).max()), 5),
                                    "n_above_0.05": int(np.sum(np.abs(gap0) > 0.05))},
        "mean_loss_per_step_deg": [round(float(v), 4) for v in np.mean(ls[:, :done], axis=0)],
        "last_5_steps_change_deg": round(float(np.mean(ls[:, done - 1]) - np.mean(ls[:, done - 6])), 4),
    }
    md.append(f"| {lim} | {n} | {best_method} {means[best_method]:.3f} | {means['ALL']:.3f} | "
              f"**{o.mean():.3f}** | {diff[0]:+.3f} [{diff[1]:+.3f}, {diff[2]:+.3f}] | "
              f"{o.mean() / e_all.mean():.3f} [{lo_r:.3f}, {hi_r:.3f}] | "
              f"{1 - o.mean() / e_all.mean():.2f} | " + " / ".join(f"{v:.3f}" for v in per_step) + " |")
  (HERE / "oracle_partial.json").write_text(json.dumps(out, indent=1) + "\n")
  (HERE / "oracle_partial.md").write_text("\n".join(md) + "\n")
  print("\n".join(md))


if __name__ == "__main__":
  main()
