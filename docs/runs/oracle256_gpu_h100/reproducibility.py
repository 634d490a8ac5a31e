"""The same command in four device calls (docs/results.md, ORACLE at 256 teachings): how far
each call's per-teaching E lies from the others'. ``call{1,2,3}_E_per_teaching.csv`` are the
first three calls' (call 1 an H200, calls 2-3 H100s), ``E_per_teaching.csv`` the fourth's
(an H100).

  python docs/runs/oracle256_gpu_h100/reproducibility.py   # from the project root
"""
from __future__ import annotations

import csv
import itertools
import pathlib

import numpy as np

HERE = pathlib.Path(__file__).parent
FILES = {1: "call1_E_per_teaching.csv", 2: "call2_E_per_teaching.csv",
         3: "call3_E_per_teaching.csv", 4: "E_per_teaching.csv"}


def _load(name: str) -> dict[tuple[str, int, str], float]:
  with open(HERE / name) as f:
    return {(r["limiter"], int(r["teaching"]), r["method"]): float(r["E_deg"])
            for r in csv.DictReader(f)}


def main() -> None:
  runs = {i: _load(f) for i, f in FILES.items()}
  keys = sorted(runs[1])
  for a, b in itertools.combinations(FILES, 2):
    for lim in ("off", "on"):
      ks = [k for k in keys if k[0] == lim]
      x, y = (np.array([runs[i][k] for k in ks]) for i in (a, b))
      d = np.abs(x - y)
      mean_move = max(abs(np.mean([runs[a][k] for k in ks if k[2] == m])
                          - np.mean([runs[b][k] for k in ks if k[2] == m]))
                      for m in {k[2] for k in ks})
      print(f"call {a} vs {b}, limiter {lim}: max |ΔE| {d.max():.4f} deg, "
            f"{int((d > 0.01).sum())} of {d.size} (teaching, method) pairs > 0.01 deg, "
            f"largest change of a method's mean {mean_move:.4f} deg")


if __name__ == "__main__":
  main()
