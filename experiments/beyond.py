"""Held-out evaluation of the compensations beyond the paper (ALL-O, ALL-T, LEARNED)
against ALL, NONE and the ORACLE: the comparison under several conditions, one summary.

  python experiments/beyond.py --mae <mae checkpoint> --compensation <learn run>/compensation \
      --out runs/beyond [--n-teachings 32] [--oracle-teachings 8] [--oracle-steps 30] \
      [--only heldout,zero_force,...] [overrides for every run]

Each condition is one comparison run (``mjx-musc`` in this process, so the runs share
compiled programs) with the paper's nine methods, ALL-O, ALL-T and LEARNED (the
checkpoint), written to ``<out>/<condition>/`` (``run.resume=true``: a completed
condition is kept, so an interrupted evaluation goes on where it stopped):

* ``heldout``: teachings of the comparison's seed 0 (the network trained on seeds 1 and
  2), ``--n-teachings`` per limiter setting, with the ORACLE on the first
  ``--oracle-teachings`` of each;
* ``zero_force``: the same without any push (``experiment.teaching.max_force=0``);
* ``force_scale_2``: every push doubled (``experiment.teaching.force_scale=2``);
* ``soft_k``: soft stiffness control (``controller.stiffness=1e4``, 10 N/mm);
* ``short_pushes``: pushes of 0.5–1.5 s (``experiment.teaching.push_duration=[0.5,1.5]``);
* ``other_motion``: another original motion (other waypoints, same duration);
* ``force_scale_3``: every push tripled (never trained on: the mixture's largest is × 2);
* ``k_25``: K = 25 N/mm (``controller.stiffness=2.5e4``; the mixture has 10 and 50);
* ``friction_10``, ``friction_40``: tendon friction 10 and 40 N, the realism regime's
  levels the mixture left out (it has 2 and 20).

The goal of each condition and limiter setting (issue 34): LEARNED's mean ``E`` at most
:data:`GOAL_RATIO` × min(E_ALL, E_NONE, E_ALL-O), or within :data:`GOAL_NEAR_ZERO_DEG`
of it where that minimum is small (``goal`` in the summary); and on the ORACLE's teachings
LEARNED closes at least :data:`GOAL_GAP_SHARE` of the ALL − ORACLE gap. The share of
keyframes where LEARNED fell back to ALL-O (outside its training range) is each
condition's ``fallback_share``.

Then ``<out>/summary.json`` (per limiter setting ``off``/``on``: the means, and the paired
differences with Student-t 95 % CIs over the same teachings: LEARNED, ALL-O, ALL-T against
ALL and NONE, and every method against the ORACLE on the ORACLE's teachings) and
``<out>/summary.md`` (the tables). The MAE must be the one the network was trained with.
"""

from __future__ import annotations

import argparse
import csv
import pathlib
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np

from mjx_musc import cli, runs, runtime

PAPER = ["ALL", "W-HS", "W-ES", "W-HE", "W-H", "W-E", "W-S", "NONE", "THETA"]
METHODS = PAPER + ["ALL-O", "ALL-T"]
#: Another original motion for ``other_motion``: the same joints' ranges, other waypoints.
OTHER_MOTION = ["experiment.motion.waypoints=[[0.2,0.8,0.7,0.8,0.4],[0.2,0.8,0.7,0.8,0.4],"
                "[0.45,0.9,0.8,0.6,0.5],[0.6,0.8,0.9,0.4,0.2],[0.35,0.95,0.65,0.9,0.4],"
                "[0.2,0.8,0.7,0.8,0.4],[0.2,0.8,0.7,0.8,0.4]]"]
CONDITIONS: dict[str, list[str]] = {
    "heldout": [],
    "zero_force": ["experiment.teaching.max_force=0"],
    "force_scale_2": ["experiment.teaching.force_scale=2"],
    "soft_k": ["controller.stiffness=1e4"],
    "short_pushes": ["experiment.teaching.push_duration=[0.5,1.5]"],
    "other_motion": OTHER_MOTION,
    "force_scale_3": ["experiment.teaching.force_scale=3"],
    "k_25": ["controller.stiffness=2.5e4"],
    "friction_10": ["realism.tendon_friction=10"],
    "friction_40": ["realism.tendon_friction=40"],
}
COMPARED = ("LEARNED", "ALL-O", "ALL-T")
#: LEARNED's goal: E ≤ GOAL_RATIO × min(ALL, NONE, ALL-O), or within GOAL_NEAR_ZERO_DEG.
GOAL_RATIO, GOAL_NEAR_ZERO_DEG = 1.05, 0.15
#: On the ORACLE's teachings LEARNED closes at least this share of the ALL − ORACLE gap.
GOAL_GAP_SHARE = 0.75


def condition_overrides(name: str, args: argparse.Namespace, extra: Sequence[str]) -> list[str]:
  """The comparison overrides of condition ``name``."""
  out = pathlib.Path(args.out).resolve() / name
  over = [f"experiment.methods=[{','.join(METHODS)}]",
          f"experiment.mae.checkpoint={args.mae}",
          f"experiment.compensation.checkpoint={args.compensation}",
          f"experiment.n_teachings={args.n_teachings}", f"experiment.name=beyond_{name}",
          f"run.dir={out}", "run.resume=true",
          "experiment.video.enabled=false",  # a video per condition is 40-50 s of nothing here
          *CONDITIONS[name]]
  if name in args.oracle_conditions.split(",") and args.oracle_teachings:
    over += ["experiment.oracle.enabled=true",
             f"experiment.oracle.n_teachings={args.oracle_teachings}",
             f"experiment.oracle.steps={args.oracle_steps}"]
  return over + list(extra)


def per_teaching(run_dir: pathlib.Path) -> dict[str, dict[str, np.ndarray]]:
  """``{limiter: {method: (N,) E}}`` of a comparison run's finite teachings."""
  with open(run_dir / "E_per_teaching.csv") as f:
    rows = list(csv.DictReader(f))
  out: dict[str, dict[str, list[float]]] = {}
  for r in rows:
    if r["finite"] == "True":
      out.setdefault(r["limiter"], {}).setdefault(r["method"], []).append(float(r["E_deg"]))
  return {lim: {m: np.asarray(v) for m, v in d.items()} for lim, d in out.items()}


def oracle_per_teaching(run_dir: pathlib.Path) -> dict[str, dict[str, np.ndarray]]:
  """``{limiter: {method or "ORACLE": (K,) E}}`` on the ORACLE's teachings (its NPZ)."""
  z = runs.load_npz(run_dir / "oracle.npz")
  labels = ["on" if x else "off" for x in z["limiter_enabled"]]
  out = {}
  for li, lim in enumerate(labels):
    ok = z["valid"][li]
    d = {m: z["E_methods"][li, ok, mi] for mi, m in enumerate(z["methods"])}
    d["ORACLE"] = z["E"][li, ok]
    out[lim] = d
  return out


def paired(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
  """Mean of ``a − b`` with its Student-t 95 % CI, and how many teachings."""
  from mjx_musc.report.stats import mean_ci

  m, _, lo, hi = mean_ci(np.asarray(a) - np.asarray(b))
  return {"mean_deg": m, "ci95_low_deg": lo, "ci95_high_deg": hi, "n": int(np.size(a))}


def condition_summary(E: dict[str, np.ndarray]) -> dict[str, Any]:
  """Means of every method, the paired differences of the new methods, and LEARNED's goal
  (module docstring)."""
  out: dict[str, Any] = {f"E_{m.replace('-', '_')}": float(np.mean(v)) for m, v in E.items()}
  out["n_teachings"] = int(np.size(E["ALL"]))
  out["paired"] = {f"{m} - {ref}": paired(E[m], E[ref]) for m in COMPARED if m in E
                   for ref in ("ALL", "NONE", "ALL-O") if ref != m}
  if "LEARNED" in E:
    refs = {m: float(np.mean(E[m])) for m in ("ALL", "NONE", "ALL-O")}
    best = min(refs, key=refs.get)
    bound = max(GOAL_RATIO * refs[best], refs[best] + GOAL_NEAR_ZERO_DEG)
    out["goal"] = {"best_reference": best, "E_best_reference": refs[best], "E_bound": bound,
                   "ratio_to_best": float(np.mean(E["LEARNED"])) / max(refs[best], 1e-12),
                   "paired_vs_best": paired(E["LEARNED"], E[best]),
                   "met": bool(np.mean(E["LEARNED"]) <= bound)}
  return out


def fallback_share(run_dir: pathlib.Path, lim: str) -> float | None:
  """The share of LEARNED's keyframes that fell back to ALL-O (``metrics.json``)."""
  import json

  m = json.loads((run_dir / "metrics.json").read_text())
  share = m.get("compensation", {}).get("fallback", {}).get("share", {})
  return share.get(lim)


def summarize(out: pathlib.Path, names: Sequence[str]) -> dict[str, Any]:
  """``summary.json`` of the conditions run into ``out``."""
  summary: dict[str, Any] = {}
  data = {n: per_teaching(out / n) for n in names if runs.is_complete(out / n)}
  for lim in ("off", "on"):
    block: dict[str, Any] = {}
    if "heldout" in data and lim in data["heldout"]:
      h = condition_summary(data["heldout"][lim])
      h["fallback_share"] = fallback_share(out / "heldout", lim)
      block.update(n_heldout_teachings=h["n_teachings"], E_ALL=h["E_ALL"], E_ALL_O=h["E_ALL_O"],
                   E_ALL_T=h["E_ALL_T"], E_LEARNED=h.get("E_LEARNED"), E_NONE=h["E_NONE"],
                   heldout=h)
      if (out / "heldout" / "oracle.npz").is_file():
        block["oracle"] = oracle_summary(out / "heldout", lim)
        block["E_ORACLE"] = block["oracle"]["E_ORACLE"]
    for name in names:
      if name != "heldout" and name in data and lim in data[name]:
        block[name] = condition_summary(data[name][lim])
        block[name]["fallback_share"] = fallback_share(out / name, lim)
        if (out / name / "oracle.npz").is_file():
          block[name]["oracle"] = oracle_summary(out / name, lim)
    summary[lim] = block
  return summary


def oracle_summary(run_dir: pathlib.Path, lim: str) -> dict[str, Any]:
  """The ORACLE's teachings of a condition: every method's mean and its paired difference
  to the ORACLE, the ORACLE's last-steps change, and the share of the ALL − ORACLE gap
  LEARNED closes (the goal: at least GOAL_GAP_SHARE)."""
  o = oracle_per_teaching(run_dir)[lim]
  out: dict[str, Any] = {
      "n_teachings": int(np.size(o["ORACLE"])),
      **{f"E_{m.replace('-', '_')}": float(np.mean(v)) for m, v in o.items()},
      "paired_vs_ORACLE": {m: paired(v, o["ORACLE"]) for m, v in o.items() if m != "ORACLE"},
      "last_steps_change_deg": _oracle_convergence(run_dir, lim)}
  if "LEARNED" in o:
    gap = float(np.mean(o["ALL"] - o["ORACLE"]))
    out["LEARNED_share_of_ALL_ORACLE_gap_closed"] = float(
        np.mean(o["ALL"] - o["LEARNED"]) / max(gap, 1e-12))
    out["goal_LEARNED_closes_share_of_gap"] = bool(
        out["LEARNED_share_of_ALL_ORACLE_gap_closed"] >= GOAL_GAP_SHARE)
  return out


def _oracle_convergence(run_dir: pathlib.Path, lim: str) -> float:
  """Mean over the ORACLE's teachings of its best E over the last 5 steps minus over all
  steps before them (0 when converged; negative: still falling), degrees."""
  z = runs.load_npz(run_dir / "oracle.npz")
  li = ["on" if x else "off" for x in z["limiter_enabled"]].index(lim)
  loss = z["loss"][li][z["valid"][li]]  # (K, steps)
  if loss.shape[-1] < 6:
    return float("nan")
  return float(np.mean(np.nanmin(loss, -1) - np.nanmin(loss[:, :-5], -1)))


def markdown(summary: dict[str, Any]) -> str:
  """The tables of ``summary.md``."""
  lines = []
  for lim, block in summary.items():
    lines += [f"## limiter {lim}", "", "| condition | n | ALL | ALL-O | ALL-T | LEARNED | NONE "
              "| LEARNED − ALL | LEARNED − NONE | ALL-O − NONE | ALL-T − NONE "
              f"| LEARNED ≤ {GOAL_RATIO:g} × best | fallback |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for name in CONDITIONS:
      c = block.get("heldout") if name == "heldout" else block.get(name)
      if not c:
        continue
      p = c["paired"]
      ci = lambda k: (f"{p[k]['mean_deg']:+.3f} [{p[k]['ci95_low_deg']:+.3f}, "
                      f"{p[k]['ci95_high_deg']:+.3f}]" if k in p else "–")
      lines.append(f"| {name} | {c['n_teachings']} | {c['E_ALL']:.3f} | {c['E_ALL_O']:.3f} | "
                   f"{c['E_ALL_T']:.3f} | {c.get('E_LEARNED', float('nan')):.3f} | "
                   f"{c['E_NONE']:.3f} | {ci('LEARNED - ALL')} | {ci('LEARNED - NONE')} | "
                   f"{ci('ALL-O - NONE')} | {ci('ALL-T - NONE')} | {goal_cell(c)} | "
                   f"{_share(c.get('fallback_share'))} |")
    for name in CONDITIONS:
      c = block if name == "heldout" else block.get(name, {})
      if "oracle" not in c:
        continue
      o = c["oracle"]
      lines += ["", f"{name}, the ORACLE's teachings ({o['n_teachings']}): ORACLE {o['E_ORACLE']:.3f}, "
                f"ALL {o['E_ALL']:.3f}, LEARNED {o.get('E_LEARNED', float('nan')):.3f}; "
                f"share of the ALL − ORACLE gap LEARNED closes "
                f"{o.get('LEARNED_share_of_ALL_ORACLE_gap_closed', float('nan')):.2f}; "
                f"ORACLE's last-5-steps change {o['last_steps_change_deg']:+.4f} deg", "",
                "| method − ORACLE | mean [95 % CI] |", "| --- | --- |"]
      for m, d in o["paired_vs_ORACLE"].items():
        lines.append(f"| {m} | {d['mean_deg']:+.3f} [{d['ci95_low_deg']:+.3f}, "
                     f"{d['ci95_high_deg']:+.3f}] |")
    lines.append("")
  return "\n".join(lines)


def goal_cell(c: dict[str, Any]) -> str:
  """``yes``/``NO`` with the ratio to the best of ALL, NONE, ALL-O (``–`` without LEARNED)."""
  g = c.get("goal")
  if not g:
    return "–"
  return (f"{'yes' if g['met'] else '**NO**'} ({g['ratio_to_best']:.2f} × "
          f"{g['best_reference']})")


def _share(v: float | None) -> str:
  return "–" if v is None else f"{100 * v:.1f} %"


def main(argv: list[str]) -> None:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  p.add_argument("--mae", required=True, help="MAE checkpoint (the network's)")
  p.add_argument("--compensation", required=True, help="LEARNED checkpoint")
  p.add_argument("--out", required=True)
  p.add_argument("--n-teachings", type=int, default=32)
  p.add_argument("--oracle-teachings", type=int, default=8)
  p.add_argument("--oracle-steps", type=int, default=30)
  p.add_argument("--oracle-conditions", default="heldout",
                 help="the conditions that run the ORACLE (comma-separated)")
  p.add_argument("--only", default=",".join(CONDITIONS))
  p.add_argument("--summary-only", action="store_true",
                 help="write the summary of the conditions already in --out, run nothing")
  args, extra = p.parse_known_args(argv)
  names = [n for n in args.only.split(",") if n]
  unknown = [n for n in names if n not in CONDITIONS]
  if unknown:
    print(f"--only: unknown condition(s) {unknown}; known: {list(CONDITIONS)}", file=sys.stderr)
    raise SystemExit(2)
  runtime.configure()
  from mjx_musc.runners.registry import load_config, run_experiment

  out = pathlib.Path(args.out).resolve()
  with cli.exit_on_run_error():
    for name in [] if args.summary_only else names:
      over = condition_overrides(name, args, extra)
      print(f"== {name}: {' '.join(CONDITIONS[name]) or 'the comparison'}", flush=True)
      run_experiment(load_config(over), overrides=over)
  summary = {"conditions": {n: CONDITIONS[n] for n in names}, "mae": str(args.mae),
             "compensation": str(args.compensation),
             **summarize(out, [n for n in CONDITIONS if (out / n).is_dir()])}
  runs.write_json(out / "summary.json", summary)
  runs.atomic_write_text(out / "summary.md", markdown({k: summary[k] for k in ("off", "on")}))
  print(markdown({k: summary[k] for k in ("off", "on")}))


if __name__ == "__main__":
  main(sys.argv[1:])
