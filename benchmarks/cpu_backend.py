#!/usr/bin/env python
"""The main job and the rollouts on a CPU with ``backend=mjx`` against ``backend=c``.

Two measurements, on this machine, in one run (``docs/benchmarks.md``, "CPU backend"):

1. **The main job** (``mjx-musc`` with the embedded default config: MAE trained in the
   run, the nine-method comparison) as a user runs it, each a fresh ``mjx-musc``
   process: ``backend=mjx`` with an empty JAX compilation cache (a user's first run),
   then again with that cache warm; the same for ``backend=c`` (whose MAE training,
   tension solve and compensation still compile in JAX). Wall seconds of the process,
   ``metrics.json``'s stage seconds, and the E table of each: per method and limiter
   setting, ``mean E(c) − mean E(mjx)``. A third MJX run with another
   ``experiment.batch_size`` (another batch layout of the same rollouts, so other float32
   rounding) gives the spread MJX has against itself; a C run with the law in NumPy
   (``MJX_MUSC_C_LAW=0``) instead of compiled, on the MJX run's MAE, gives the spread of
   two float64 implementations that differ by an ulp in ``sin``/``tanh``.
2. **Rollout throughput** of :func:`mjx_musc.sim.rollouts.batch_rollout_chunks` (the protocol's
   function: default realism, load-cell noise drawn as the protocol draws it) for both
   backends at batch 64 … 1024, in a process pinned (``os.sched_setaffinity``) to 1, 2 and
   all CPUs, and of the C rollouts with the law in NumPy between steps
   (``c-numpy-law``). MJX is compiled before it is timed (compile seconds reported apart).

Usage::

  python benchmarks/cpu_backend.py --json docs/benchmarks/cpu_backend.json
  python benchmarks/cpu_backend.py --no-main-job --batches 64 --json /tmp/steps.json
  python benchmarks/cpu_backend.py --main-overrides experiment.n_teachings=4 ...  # shrunken
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time
from typing import Any

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from common import cpu_name, package_versions, write_results  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  p.add_argument("--no-main-job", action="store_true", help="skip the main-job runs")
  p.add_argument("--no-layout-check", action="store_true",
                 help="skip the MJX run with another batch layout")
  p.add_argument("--layout-batch-size", type=int, default=16,
                 help="experiment.batch_size of the MJX layout check (default 16)")
  p.add_argument("--main-overrides", nargs="*", default=[],
                 help="extra overrides of every main-job run (e.g. a shrunken config)")
  p.add_argument("--main-repeats", type=int, default=1,
                 help="cold + warm main jobs of each backend, alternating mjx and c, each "
                      "repeat with fresh caches (default 1); the JSON adds their minima and "
                      "medians (a shared VM's speed drifts by 10-20 %% between runs)")
  p.add_argument("--no-steps", action="store_true", help="skip the throughput part")
  p.add_argument("--agreement", action="store_true",
                 help="only the engine-agreement runs (each backend's own MAE, one MAE, the "
                      "exact body model) and their comparison; no timing runs")
  p.add_argument("--work-dir", type=str, default=None,
                 help="directory of the runs (default: a fresh temporary one); a run whose "
                      "result is there already is read, not rerun (resume a benchmark)")
  p.add_argument("--batches", type=int, nargs="+", default=[64, 256, 1024])
  p.add_argument("--keyframes", type=int, default=5, help="keyframes per rollout (0.2 s)")
  p.add_argument("--cores", type=int, nargs="+", default=None,
                 help="CPU counts of the throughput part (default: 1, 2 and all)")
  p.add_argument("--repeats", type=int, default=2)
  p.add_argument("--json", type=str, default=None, help="write the results here")
  p.add_argument("--worker", type=str, default=None, help=argparse.SUPPRESS)
  return p.parse_args(argv)


# ------------------------------------------------------------------ the main job


def _e_table(run_dir: pathlib.Path) -> dict[str, float]:
  with open(run_dir / "E_table.csv") as f:
    return {f"{r['limiter']}/{r['method']}": float(r["mean_deg"]) for r in csv.DictReader(f)}


def main_job(name: str, backend: str, cache: pathlib.Path, out: pathlib.Path,
             extra: list[str], env: dict[str, str] | None = None) -> dict[str, Any]:
  """One ``mjx-musc`` process; its wall seconds, stage seconds and E table (read from
  ``<out>/<name>.json`` when an earlier invocation measured it); ``env`` is added to
  the process's environment."""
  done = out / f"{name}.json"
  if done.is_file():
    print(f"  {name}: measured earlier ({done})", flush=True)
    return json.loads(done.read_text())
  run_dir = out / name
  cmd = [sys.executable, "-m", "mjx_musc.cli", f"backend={backend}", f"run.dir={run_dir}",
         f"run.jax_cache_dir={cache}", *extra,
         "hydra/job_logging=none", "hydra/hydra_logging=none"]
  print(f"$ {' '.join(cmd[1:])}", flush=True)
  t0 = time.perf_counter()
  proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True,
                        env={**os.environ, "JAX_PLATFORMS": "cpu", **(env or {})})
  wall = time.perf_counter() - t0
  (out / f"{name}.log").write_text(proc.stdout + proc.stderr)
  if proc.returncode:
    raise RuntimeError(f"{name}: exit {proc.returncode}; see {out / name}.log:\n"
                       + proc.stderr[-3000:])
  metrics = json.loads((run_dir / "metrics.json").read_text())
  res = {"name": name, "backend": backend, "wall_s": wall, "total_s": metrics["total_s"],
         "stage_s": metrics["stage_s"], "teaching_s": metrics["teaching"]["seconds"],
         "E": _e_table(run_dir), "rollout_backend": metrics.get("rollout_backend"),
         "rollout_law": metrics.get("rollout_law")}
  done.write_text(json.dumps(res))
  print(f"  {name}: {wall:.1f} s wall ({metrics['total_s']:.1f} s in the run); stages "
        + ", ".join(f"{k} {v:.1f}" for k, v in metrics["stage_s"].items()), flush=True)
  return res


def divergence(a: pathlib.Path, b: pathlib.Path) -> dict[str, Any]:
  """Where two runs of the same MAE and teachings part: per limiter setting and teaching,
  max over time of |θ_data(a) − θ_data(b)| and of |E(a) − E(b)| over methods (deg)."""
  import numpy as np

  from mjx_musc import runs

  ta, tb = runs.load_npz(a / "teaching.npz"), runs.load_npz(b / "teaching.npz")
  ra, rb = runs.load_npz(a / "reproduction.npz"), runs.load_npz(b / "reproduction.npz")
  d_theta = np.rad2deg(np.abs(ta["teaching_theta"] - tb["teaching_theta"])).max(axis=(2, 3))
  d_orig = float(np.rad2deg(np.abs(ta["original_theta"] - tb["original_theta"])).max())
  d_e = np.abs(ra["E"] - rb["E"]).max(axis=2)  # (L, N)
  return {"original_theta_max_deg": d_orig,
          "teaching_theta_max_deg": d_theta.tolist(), "teaching_E_max_deg": d_e.tolist(),
          "teachings_E_over_0.02_deg": [int((x > 0.02).sum()) for x in d_e],
          "teachings": int(d_e.shape[1])}


def _diff(a: dict[str, float], b: dict[str, float]) -> dict[str, float]:
  return {k: a[k] - b[k] for k in a}


#: The engine-agreement goals (issue 32), limiter off: |ΔE| per method, |Δθ_orig|, the
#: largest |θ_mjx − θ_c| at a teaching keyframe (deg), the MJX-data MAE's h_l error
#: against the C-data MAE's (ratio).
AGREEMENT_GOALS = {"E_deg": 0.05, "original_deg": 0.05, "teaching_keyframe_deg": 0.5,
                   "h_l_ratio": 0.10}


def _physics(run_dir: pathlib.Path) -> dict[str, Any]:
  metrics = json.loads((run_dir / "metrics.json").read_text())
  orig = next(r for r in metrics["physics_check"] if r["what"] == "original motion")
  test = (metrics.get("mae") or {}).get("test") or {}
  return {"original_posture_error_mean_deg": orig.get("posture_error_mean_deg"),
          "mae_test_h_l_mean_mm": test.get("h_l_mean_mm"),
          "mae_test_est_mean_deg": test.get("est_mean_deg"),
          # the physics check's tendon-path check: jumps, largest |L − L_C(θ)| (mm)
          "path_jumps": {r["what"]: [r.get("path_jumps"), r.get("path_jump_max_mm")]
                         for r in metrics["physics_check"] if "path_jumps" in r}}


def engine_agreement(out: pathlib.Path, a: str, b: str) -> dict[str, Any]:
  """``backend=mjx`` run ``a`` against ``backend=c`` run ``b`` of one body model: E per
  method and limiter setting, the original motion, every teaching keyframe's θ."""
  import numpy as np

  from mjx_musc import runs

  ra, rb = json.loads((out / f"{a}.json").read_text()), json.loads((out / f"{b}.json").read_text())
  d_e = _diff(ra["E"], rb["E"])
  ta, tb = runs.load_npz(out / a / "teaching.npz"), runs.load_npz(out / b / "teaching.npz")
  # (L, N, T, joints): limiter setting, teaching, keyframe, joint
  d_theta = np.rad2deg(np.abs(ta["teaching_theta"] - tb["teaching_theta"]))
  d_orig = np.rad2deg(np.abs(ta["original_theta"] - tb["original_theta"]))
  pa, pb = _physics(out / a), _physics(out / b)
  limiters = sorted({k.split("/")[0] for k in d_e})
  per = {}
  for li, lim in enumerate(limiters):
    e_max = max(abs(v) for k, v in d_e.items() if k.startswith(lim + "/"))
    per[lim] = {"E_max_abs_diff_deg": e_max,
                "teaching_keyframe_max_abs_diff_deg": float(d_theta[li].max()),
                "teaching_keyframes_over_0.5_deg": int((d_theta[li].max(-1) > 0.5).sum()),
                "teaching_keyframes": int(np.prod(d_theta[li].shape[:-1])),
                "original_max_abs_diff_deg": float(d_orig[li].max())}
  g = AGREEMENT_GOALS
  off = per.get("off", {})
  orig_gap = abs(pa["original_posture_error_mean_deg"] - pb["original_posture_error_mean_deg"])
  checks = {"E_off": off.get("E_max_abs_diff_deg", np.inf) <= g["E_deg"],
            "original_motion": orig_gap <= g["original_deg"],
            "teaching_keyframes_off": off.get("teaching_keyframe_max_abs_diff_deg", np.inf)
            <= g["teaching_keyframe_deg"]}
  return {"mjx": a, "c": b, "E_mjx_minus_c_deg": d_e, "per_limiter": per,
          "original_posture_error_mean_deg": {"mjx": pa["original_posture_error_mean_deg"],
                                              "c": pb["original_posture_error_mean_deg"],
                                              "abs_diff": orig_gap},
          "path_jumps": {"mjx": pa["path_jumps"], "c": pb["path_jumps"]},
          "goals": g, "checks": checks, "agree": all(checks.values())}


def run_agreement(args: argparse.Namespace, out: pathlib.Path) -> dict[str, Any]:
  """The engine-agreement runs: each backend's main job with its own MAE, both on the MJX
  run's MAE, both with the exact body model (``experiment.body_model=exact``)."""
  extra = list(args.main_overrides)
  runs = {}
  for backend in ("mjx", "c"):
    runs[f"{backend}_cold"] = main_job(f"{backend}_cold", backend, out / f"jax_cache_{backend}",
                                       out, extra)
  ckpt = [f"experiment.mae.checkpoint={out / 'mjx_cold' / 'checkpoint'}"]
  for backend in ("mjx", "c"):
    runs[f"{backend}_same_mae"] = main_job(f"{backend}_same_mae", backend,
                                           out / f"jax_cache_{backend}", out, extra + ckpt)
    runs[f"{backend}_exact"] = main_job(f"{backend}_exact", backend,
                                        out / f"jax_cache_{backend}", out,
                                        extra + ["experiment.body_model=exact"])
  # Two float64 implementations (the law in NumPy against compiled, ~1 ulp apart in
  # sin/tanh) on the same MAE: the limiter's switching amplifies any rounding, so this is
  # the floor of agreement with the limiter on.
  runs["c_numpy_same_mae"] = main_job("c_numpy_same_mae", "c", out / "jax_cache_c", out,
                                      extra + ckpt, env={"MJX_MUSC_C_LAW": "0"})
  h_mjx = _physics(out / "mjx_cold")["mae_test_h_l_mean_mm"]
  h_c = _physics(out / "c_cold")["mae_test_h_l_mean_mm"]
  res = {"same_mae": engine_agreement(out, "mjx_same_mae", "c_same_mae"),
         "exact": engine_agreement(out, "mjx_exact", "c_exact"),
         "c_numpy_law_vs_c_compiled_same_mae": engine_agreement(out, "c_numpy_same_mae",
                                                                "c_same_mae"),
         "mae_h_l_mean_mm": {"mjx_data": h_mjx, "c_data": h_c,
                             "rel_diff": abs(h_mjx - h_c) / h_c,
                             "within_goal": abs(h_mjx - h_c) / h_c <= AGREEMENT_GOALS["h_l_ratio"]},
         "E_mjx_minus_c_own_mae_deg": _diff(runs["mjx_cold"]["E"], runs["c_cold"]["E"])}
  res["agree"] = (res["same_mae"]["agree"] and res["exact"]["agree"]
                  and res["mae_h_l_mean_mm"]["within_goal"])
  for k in ("same_mae", "exact", "c_numpy_law_vs_c_compiled_same_mae"):
    r = res[k]
    print(f"agreement ({k}): " + "; ".join(
        f"limiter {lim}: max |ΔE| {v['E_max_abs_diff_deg']:.4f}°, teaching keyframes max "
        f"|Δθ| {v['teaching_keyframe_max_abs_diff_deg']:.3f}° ({v['teaching_keyframes_over_0.5_deg']}"
        f" of {v['teaching_keyframes']} > 0.5°)" for lim, v in r["per_limiter"].items())
        + f"; original |Δ mean error| {r['original_posture_error_mean_deg']['abs_diff']:.4f}°"
        + f" -> {'agree' if r['agree'] else 'DISAGREE'} {r['checks']}")
  h = res["mae_h_l_mean_mm"]
  print(f"MAE h_l: MJX data {h['mjx_data']:.3f} mm, C data {h['c_data']:.3f} mm "
        f"({h['rel_diff']:.1%})")
  return res


def run_main_jobs(args: argparse.Namespace, out: pathlib.Path) -> dict[str, Any]:
  runs = {}
  extra = list(args.main_overrides)
  for backend in ("mjx", "c"):
    cache = out / f"jax_cache_{backend}"  # empty: the user's first run
    runs[f"{backend}_cold"] = main_job(f"{backend}_cold", backend, cache, out, extra)
    runs[f"{backend}_warm"] = main_job(f"{backend}_warm", backend, cache, out, extra)
  if not args.no_layout_check:
    runs["mjx_layout"] = main_job(
        "mjx_layout", "mjx", out / "jax_cache_mjx", out,
        extra + [f"experiment.batch_size={args.layout_batch_size}"])
  # Each backend's run trains its own MAE on its own rollouts, so the E tables above differ
  # by the MAE too. With the MJX run's checkpoint both load one MAE: rollouts only.
  ckpt = [f"experiment.mae.checkpoint={out / 'mjx_cold' / 'checkpoint'}"]
  for backend in ("mjx", "c"):
    runs[f"{backend}_same_mae"] = main_job(f"{backend}_same_mae", backend,
                                           out / f"jax_cache_{backend}", out, extra + ckpt)
  # The same MAE and C MuJoCo, the law in NumPy instead of compiled: two float64
  # implementations that differ only in how libm and NumPy round sin/tanh (~1 ulp).
  runs["c_numpy_same_mae"] = main_job("c_numpy_same_mae", "c", out / "jax_cache_c", out,
                                      extra + ckpt, env={"MJX_MUSC_C_LAW": "0"})
  for r in range(2, args.main_repeats + 1):
    for backend in ("mjx", "c"):
      cache = out / f"jax_cache_{backend}_r{r}"
      for kind in ("cold", "warm"):
        runs[f"{backend}_{kind}_r{r}"] = main_job(f"{backend}_{kind}_r{r}", backend, cache,
                                                  out, extra)
  d_c = _diff(runs["c_cold"]["E"], runs["mjx_cold"]["E"])
  d_same = _diff(runs["c_same_mae"]["E"], runs["mjx_same_mae"]["E"])
  d_ulp = _diff(runs["c_numpy_same_mae"]["E"], runs["c_same_mae"]["E"])
  res = {"runs": runs,
         "main_job_seconds_mjx": runs["mjx_cold"]["wall_s"],
         "main_job_seconds_c": runs["c_cold"]["wall_s"],
         "main_job_seconds_mjx_warm": runs["mjx_warm"]["wall_s"],
         "main_job_seconds_c_warm": runs["c_warm"]["wall_s"],
         "ratio_cold": runs["mjx_cold"]["wall_s"] / runs["c_cold"]["wall_s"],
         "ratio_warm": runs["mjx_warm"]["wall_s"] / runs["c_warm"]["wall_s"],
         "E_c_minus_mjx_deg": d_c,
         "E_c_minus_mjx_same_mae_deg": d_same,
         "E_c_minus_mjx_same_mae_max_abs_deg": max(abs(v) for v in d_same.values()),
         "same_mae_divergence": divergence(out / "c_same_mae", out / "mjx_same_mae"),
         "E_c_numpy_law_minus_c_compiled_same_mae_deg": d_ulp,
         "E_c_numpy_law_minus_c_compiled_same_mae_max_abs_deg": max(
             abs(v) for v in d_ulp.values()),
         "ulp_divergence": divergence(out / "c_numpy_same_mae", out / "c_same_mae"),
         "E_c_minus_mjx_max_abs_deg": max(abs(v) for v in d_c.values()),
         "E_mjx_warm_minus_cold_max_abs_deg": max(
             abs(v) for v in _diff(runs["mjx_warm"]["E"], runs["mjx_cold"]["E"]).values())}
  if args.main_repeats > 1:
    import statistics

    walls = {f"{be}_{kind}": [runs[f"{be}_{kind}"]["wall_s"]]
             + [runs[f"{be}_{kind}_r{r}"]["wall_s"] for r in range(2, args.main_repeats + 1)]
             for be in ("mjx", "c") for kind in ("cold", "warm")}
    res["repeats"] = {
        "wall_s": walls,
        "min_s": {k: min(v) for k, v in walls.items()},
        "median_s": {k: statistics.median(v) for k, v in walls.items()},
        "ratio_cold_of_minima": min(walls["mjx_cold"]) / min(walls["c_cold"]),
        "ratio_warm_of_minima": min(walls["mjx_warm"]) / min(walls["c_warm"]),
        "ratio_cold_of_medians": (statistics.median(walls["mjx_cold"])
                                  / statistics.median(walls["c_cold"])),
        "ratio_warm_of_medians": (statistics.median(walls["mjx_warm"])
                                  / statistics.median(walls["c_warm"]))}
    print("repeats: " + json.dumps({k: v for k, v in res["repeats"].items()
                                   if k.startswith("ratio")}))
  if "mjx_layout" in runs:
    d_l = _diff(runs["mjx_layout"]["E"], runs["mjx_cold"]["E"])
    res["E_mjx_layout_minus_mjx_deg"] = d_l
    res["E_mjx_layout_minus_mjx_max_abs_deg"] = max(abs(v) for v in d_l.values())
  print(f"main job: mjx {res['main_job_seconds_mjx']:.1f} s cold / "
        f"{res['main_job_seconds_mjx_warm']:.1f} s warm; c {res['main_job_seconds_c']:.1f} s "
        f"cold / {res['main_job_seconds_c_warm']:.1f} s warm; ratio {res['ratio_cold']:.2f} "
        f"cold, {res['ratio_warm']:.2f} warm")
  print(f"max |E(c) − E(mjx)|, one MAE: {res['E_c_minus_mjx_same_mae_max_abs_deg']:.4f}°; "
        "C with the NumPy law − C compiled, one MAE: "
        f"{res['E_c_numpy_law_minus_c_compiled_same_mae_max_abs_deg']:.4f}°")
  print(f"max |E(c) − E(mjx)|, each its own MAE: {res['E_c_minus_mjx_max_abs_deg']:.4f}°"
        + (f"; max |E(mjx, batch {args.layout_batch_size}) − E(mjx)|: "
           f"{res['E_mjx_layout_minus_mjx_max_abs_deg']:.4f}°" if "mjx_layout" in runs else ""))
  return res


# ------------------------------------------------------------------ throughput


def steps_worker(args: argparse.Namespace) -> dict[str, Any]:
  """In this (pinned) process: steps/s of both backends at every batch."""
  import jax

  import mjx_musc as mm
  from mjx_musc.model import scenarios
  from mjx_musc.sim import rollouts

  body = mm.load_body()
  params = mm.sim_params(body)
  spec = mm.rollout_spec(body, args.keyframes)
  n = max(args.batches)
  scen = scenarios.random_push_scenarios(jax.random.PRNGKey(0), body, params, n,
                                         args.keyframes, max_force=50.0)
  from mjx_musc.sim import reference

  rows = []
  for backend in ("mjx", "c", "c-numpy-law"):
    for b in args.batches:
      sc = jax.tree.map(lambda x: x[:b], scen)
      pb = mm.broadcast_params(params, b)
      if backend == "c-numpy-law":  # the C rollouts with the law in NumPy between steps
        ref = reference.BatchReference(body, b, nthread=rollouts.usable_cpus(), law="numpy")
        run = lambda ref=ref, pb=pb, sc=sc: ref.rollout(pb, sc, spec)
      else:
        run = lambda pb=pb, sc=sc, backend=backend: rollouts.batch_rollout_chunks(
            body, pb, sc, spec, chunk=b, keep=("theta",), backend=backend)
      t0 = time.perf_counter()
      run()  # MJX: the compile; C: the Batch allocation and the noise program
      first = time.perf_counter() - t0
      walls = []
      for _ in range(args.repeats):
        t0 = time.perf_counter()
        run()
        walls.append(time.perf_counter() - t0)
      wall = min(walls)
      rows.append({"backend": backend, "batch": b, "cpus": rollouts.usable_cpus(),
                   "first_call_s": first, "wall_s": wall,
                   "steps_per_s": b * spec.physics_steps / wall})
      print(f"  {backend:>3} batch {b:>5} on {rollouts.usable_cpus()} CPU(s): "
            f"{rows[-1]['steps_per_s']:.3g} steps/s (first call {first:.1f} s)", flush=True)
  return {"rows": rows, "physics_steps": spec.physics_steps}


def run_steps(args: argparse.Namespace, out: pathlib.Path) -> dict[str, Any]:
  all_cpus = sorted(os.sched_getaffinity(0))
  cores = args.cores or sorted({1, 2, len(all_cpus)} & set(range(1, len(all_cpus) + 1)))
  rows = []
  for k in cores:
    path = out / f"steps_{k}.json"
    if path.is_file():  # measured by an earlier invocation
      rows += json.loads(path.read_text())["rows"]
      continue
    cmd = [sys.executable, __file__, "--worker", str(path), "--batches",
           *map(str, args.batches), "--keyframes", str(args.keyframes),
           "--repeats", str(args.repeats)]
    print(f"throughput on {k} CPU(s): {all_cpus[:k]}", flush=True)
    # XLA and mujoco.batch size their thread pools from the affinity set at start.
    subprocess.run(cmd, check=True, cwd=ROOT, env={**os.environ, "JAX_PLATFORMS": "cpu"},
                   preexec_fn=lambda k=k: os.sched_setaffinity(0, all_cpus[:k]))
    rows += json.loads(path.read_text())["rows"]
  best = lambda be: max((r for r in rows if r["backend"] == be and r["cpus"] == max(cores)),
                        key=lambda r: r["steps_per_s"])
  res = {"rows": rows, "best_mjx": best("mjx"), "best_c": best("c"),
         "best_c_numpy_law": best("c-numpy-law"),
         "steps_ratio_c_over_mjx": best("c")["steps_per_s"] / best("mjx")["steps_per_s"]}
  print(f"best on {max(cores)} CPUs: c {res['best_c']['steps_per_s']:.3g} steps/s (batch "
        f"{res['best_c']['batch']}), mjx {res['best_mjx']['steps_per_s']:.3g} (batch "
        f"{res['best_mjx']['batch']}): c/mjx {res['steps_ratio_c_over_mjx']:.2f}")
  return res


def main(argv: list[str] | None = None) -> dict[str, Any]:
  args = parse_args(argv)
  from mjx_musc import runtime

  runtime.configure()  # full-precision float32 matmuls, as every mjx-musc run
  if args.worker:
    pathlib.Path(args.worker).write_text(json.dumps(steps_worker(args)))
    return {}
  out = (pathlib.Path(args.work_dir) if args.work_dir
         else pathlib.Path(tempfile.mkdtemp(prefix="cpu_backend_")))
  out.mkdir(parents=True, exist_ok=True)
  print(f"CPU: {cpu_name()}, {len(os.sched_getaffinity(0))} usable CPUs; work in {out}")
  results: dict[str, Any] = {
      "meta": {"cpu": cpu_name(), "cpus": len(os.sched_getaffinity(0)),
               "versions": package_versions(), "argv": sys.argv[1:] if argv is None else argv,
               "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "work_dir": str(out)}}
  if args.agreement:
    results["agreement"] = run_agreement(args, out)
  elif not args.no_main_job:
    results.update(run_main_jobs(args, out))
  if not args.no_steps:
    results["throughput"] = run_steps(args, out)
  if args.json:
    write_results(args.json, results)
  return results


if __name__ == "__main__":
  main()
