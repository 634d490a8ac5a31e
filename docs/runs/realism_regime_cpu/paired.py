"""Paired differences of the realism regime (issue 33): per friction point and limiter
setting, the methods that matter against NONE and THETA, and the friction-trained MAE
against the default one on the same teachings.

Both sweeps use the same seed, so teaching ``i`` of a point is the same push, noise and
original motion in ``default_mae/`` and in ``own_mae/<job>/``; a difference between the
body models is paired over teachings. Intervals: Student-t of the paired mean difference
(``mjx_musc.report.stats.mean_ci``), teachings valid in both.

  python docs/runs/realism_regime_cpu/paired.py      # from the project root: paired.{json,md}
  python docs/runs/realism_regime_cpu/paired.py docs/runs/realism_regime_gpu_h100  # another sweep
                                                     # (its E.npz; paired.{json,md} beside it)
"""
from __future__ import annotations

import json
import pathlib
import sys

import numpy as np

from mjx_musc.report.stats import mean_ci

HERE = pathlib.Path(__file__).parent
#: (method, reference) pairs within one body model: E_method − E_reference.
PAIRS = [("ALL", "NONE"), ("ALL", "THETA"), ("ALL-O", "NONE"), ("ALL-O", "ALL"),
         ("ALL-T", "NONE"), ("LEARNED", "NONE"), ("LEARNED", "ALL-O"), ("THETA", "NONE")]
#: The paper's limiter-off ordering, best first (ALL > W-H > W-S > NONE > THETA: E rising),
#: for the paper's methods and for their -O twins (terms relative to the measured original).
CHAINS = {"paper": ["ALL", "W-H", "W-S", "NONE", "THETA"],
          "-O twins": ["ALL-O", "W-H-O", "W-S-O", "NONE", "THETA"]}
#: methods compared across body models: E(own MAE) − E(default MAE).
ACROSS = ["ALL", "ALL-O", "THETA", "NONE"]


def load(path: pathlib.Path) -> dict:
  d = np.load(path)
  return {k: d[k] for k in d.files}


def points_of(d: dict) -> list[tuple[float, ...]]:
  return [tuple(float(v) for v in row) for row in d["point_values"]]


def ci(x: np.ndarray) -> list[float]:
  m, _, lo, hi = mean_ci(x)
  return [round(m, 4), round(lo, 4), round(hi, 4)]


def main(argv: list[str]) -> None:
  sweep = pathlib.Path(argv[0]) if argv else HERE / "default_mae"
  out = sweep if argv else HERE
  default = load(sweep / "E.npz")
  axes = [str(a) for a in default["axis_names"]]
  own = {}
  for job in sorted(HERE.glob("own_mae*/*/E.npz")) if not argv else []:
    d = load(job)
    for i, pt in enumerate(points_of(d)):
      own[pt] = (d, i)
  methods = [str(m) for m in default["methods"]]
  rows = []
  for i, pt in enumerate(points_of(default)):
    for j, lim in enumerate(default["limiter"]):
      v = default["valid"][i, j]
      E = default["E"][i, j]
      row = {"point": dict(zip(axes, pt)), "limiter": bool(lim), "n": int(v.sum()),
             "pairs": {}, "own_minus_default": {}}
      for m, r in PAIRS:
        if m in methods and r in methods:
          row["pairs"][f"{m} - {r}"] = ci(E[v, methods.index(m)] - E[v, methods.index(r)])
      row["chains"] = {}
      for name, chain in CHAINS.items():
        steps = [ci(E[v, methods.index(b)] - E[v, methods.index(a)])
                 for a, b in zip(chain, chain[1:])]
        row["chains"][name] = {"steps": steps,
                               "resolved": all(s[1] > 0 for s in steps),
                               "ratio_first_last": round(float(E[v, methods.index(chain[0])].mean()
                                                               / E[v, methods.index(chain[-1])].mean()), 4)}
      if pt in own:
        d, k = own[pt]
        om = [str(m) for m in d["methods"]]
        both = v & d["valid"][k, j]
        for m in ACROSS:
          row["own_minus_default"][m] = ci(d["E"][k, j][both, om.index(m)]
                                           - E[both, methods.index(m)])
        row["own_minus_default"]["EST on data"] = ci(d["est_data_deg"][k, j][both]
                                                     - default["est_data_deg"][i, j][both])
        row["own_minus_default"]["n"] = int(both.sum())
      rows.append(row)
  (out / "paired.json").write_text(json.dumps(rows, indent=1) + "\n")
  f = lambda c: f"{c[0]:+.2f} [{c[1]:+.2f}, {c[2]:+.2f}]"  # noqa: E731
  heads = [f"{m} − {r}" for m, r in PAIRS]
  lines = ["| tendon fr. N | joint fr. N·m | bias N | degr. | limiter | " + " | ".join(heads)
           + " |", "|" + "---|" * (5 + len(heads))]
  for row in rows:
    p = row["point"]
    cells = [f(row["pairs"][f"{m} - {r}"]) if f"{m} - {r}" in row["pairs"] else "—"
             for m, r in PAIRS]
    lines.append(f"| {p[axes[0]]:g} | {p[axes[1]]:g} | {p[axes[2]]:g} | {p[axes[3]]:g} | "
                 f"{'on' if row['limiter'] else 'off'} | " + " | ".join(cells) + " |")
  for name, chain in CHAINS.items():
    steps = [f"{b} − {a}" for a, b in zip(chain, chain[1:])]
    lines += ["", f"The paper's ordering, {name} ({' > '.join(chain)}: each step's E difference, "
              "all > 0 for the ordering; 'yes' where every interval is above 0):", "",
              "| tendon fr. N | joint fr. N·m | bias N | degr. | limiter | " + " | ".join(steps)
              + f" | E_{chain[0]}/E_{chain[-1]} | ordering |", "|" + "---|" * (7 + len(steps))]
    for row in rows:
      p, c = row["point"], row["chains"][name]
      lines.append(f"| {p[axes[0]]:g} | {p[axes[1]]:g} | {p[axes[2]]:g} | {p[axes[3]]:g} | "
                   f"{'on' if row['limiter'] else 'off'} | " + " | ".join(f(x) for x in c["steps"])
                   + f" | {c['ratio_first_last']:.2f} | {'yes' if c['resolved'] else '—'} |")
  if any(row["own_minus_default"] for row in rows):
    lines += ["", "Friction-trained MAE − default MAE (same teachings):", "",
              "| tendon fr. N | joint fr. N·m | bias N | limiter | n | " + " | ".join(ACROSS)
              + " | EST on data |", "|" + "---|" * (6 + len(ACROSS))]
  for row in rows:
    o = row["own_minus_default"]
    if not o:
      continue
    p = row["point"]
    lines.append(f"| {p[axes[0]]:g} | {p[axes[1]]:g} | {p[axes[2]]:g} | "
                 f"{'on' if row['limiter'] else 'off'} | "
                 f"{o['n']} | " + " | ".join(f(o[m]) for m in ACROSS + ["EST on data"])
                 + " |")
  (out / "paired.md").write_text("\n".join(lines) + "\n")
  print("\n".join(lines))


if __name__ == "__main__":
  main(sys.argv[1:])
