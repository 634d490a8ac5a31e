#!/usr/bin/env python
"""Latency and throughput of CTRL's tension solve through the MAE (docs/design.md §4).

One solve is what the robot runs every control period for a target posture ``θ_ref``
(:func:`mjx_musc.model.body_model.ctrl_solution` with the MAE's ``h_l``): the gravity torque
``τ(θ_ref)`` by MJX inverse dynamics, the muscle Jacobian ``G = ∂h_l/∂θ`` through the
network by forward-mode autodiff, a fixed number of projected-gradient iterations for
``f_ref ≥ f_min`` and ``l_ref = h_l(θ_ref, f_ref) + l_comp(f_ref)``.

* **single**: one jitted, unbatched solve, timed call by call after warm-up
  (median / p90 / min in ms) on the CPU — the paper's budget is one 8 ms control period
  — and on the default device if that is not the CPU. Baseline in the same run: the
  same solve with the exact body model ``h_l = L(θ) − g⁻¹(f)``.
* **batched**: :func:`mjx_musc.model.mae.batch_ctrl` (``vmap``) for each batch size on the
  default device, solves/s.

The MAE is a checkpoint (``--checkpoint``) or, by default, a freshly initialised network
of the default size (``MAEConfig()``, or ``--hidden``): the cost of a solve does not
depend on the weights' values.

Examples::

  python benchmarks/tension_solve.py                       # CPU here
  python benchmarks/tension_solve.py --batches 1 1024 65536 --json out.json
  python benchmarks/tension_solve.py --checkpoint runs/mae/<stamp>/checkpoint
"""

from __future__ import annotations

import argparse
import json
import pathlib
import platform
import sys
import time
from typing import Any

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from a checkout without installing
  sys.path.insert(0, str(ROOT))

CONTROL_PERIOD_MS = 8.0


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
  p = argparse.ArgumentParser(description="CTRL tension-solve latency and throughput.")
  p.add_argument("--checkpoint", type=str, default=None, help="MAE checkpoint directory")
  p.add_argument("--hidden", type=int, nargs="+", default=None,
                 help="hidden widths of a fresh MAE (default: MAEConfig's)")
  p.add_argument("--iterations", type=int, default=400, help="solver iterations (default 400)")
  p.add_argument("--f-min", type=float, default=20.0, help="lower tension bound, N")
  p.add_argument("--calls", type=int, default=200, help="timed single solves (default 200)")
  p.add_argument("--batches", type=int, nargs="+", default=[1, 16, 256, 4096],
                 help="batch sizes of the batched solve (default 1 16 256 4096)")
  p.add_argument("--repeats", type=int, default=3, help="timed batched calls (best kept)")
  p.add_argument("--seed", type=int, default=0)
  p.add_argument("--json", type=str, default=None, help="write the results here")
  args = p.parse_args(argv)
  if args.calls < 1 or args.repeats < 1 or args.iterations < 1 or min(args.batches) < 1:
    p.error("--calls, --repeats, --iterations and --batches must be >= 1")
  return args


def _model(body: Any, args: argparse.Namespace) -> Any:
  from mjx_musc.model import datasets, mae
  from mjx_musc.sim.params import RealismConfig, sim_params

  if args.checkpoint:
    return mae.load_mae(args.checkpoint, body=body)
  cfg = mae.MAEConfig() if args.hidden is None else mae.MAEConfig(hidden_sizes=tuple(args.hidden))
  ds = datasets.analytic_samples(body, sim_params(body, realism=RealismConfig(enabled=False)),
                                 n_samples=256, seed=args.seed)
  return mae.init_model(cfg, mae.fit_normalizer(ds), n_joints=ds.n_joints,
                        n_muscles=ds.n_muscles, joint_names=body.spec.joint_names,
                        muscle_names=body.spec.muscle_names)


def time_single(fn: Any, thetas: Any, calls: int) -> dict[str, float]:
  """Per-call wall times (ms) of ``fn(θ)`` over ``calls`` targets, after a warm-up call."""
  import jax
  import numpy as np

  t0 = time.perf_counter()
  jax.block_until_ready(fn(thetas[0]))
  compile_s = time.perf_counter() - t0
  times = []
  for i in range(calls):
    th = thetas[i % thetas.shape[0]]
    t = time.perf_counter()
    jax.block_until_ready(fn(th))
    times.append(time.perf_counter() - t)
  ms = 1e3 * np.asarray(times)
  return {"compile_s": compile_s, "median_ms": float(np.median(ms)),
          "p90_ms": float(np.percentile(ms, 90)), "min_ms": float(ms.min()),
          "max_ms": float(ms.max()), "calls": calls}


def main(argv: list[str] | None = None) -> dict[str, Any]:
  args = parse_args(argv)
  from mjx_musc import runtime

  runtime.configure()  # full-precision float32 matmuls, as every mjx-musc run
  import jax
  import numpy as np

  import mjx_musc as mm
  from mjx_musc.model import body_model, mae, scenarios
  from mjx_musc.sim.params import RealismConfig, sim_params

  body = mm.load_body()
  nominal = sim_params(body, realism=RealismConfig(enabled=False))
  model = _model(body, args)
  dev = jax.devices()[0]
  print(f"default device: {dev.platform} ({dev.device_kind}); CPU: {platform.processor() or platform.machine()}; "
        f"MAE hidden {list(model.config.hidden_sizes)}; {args.iterations} iterations; "
        f"jax {jax.__version__}", flush=True)
  out: dict[str, Any] = {"device": f"{dev.platform}:{dev.device_kind}",
                         "hidden_sizes": list(model.config.hidden_sizes),
                         "iterations": args.iterations, "single": [], "batched": []}
  kw = dict(f_min=args.f_min, iterations=args.iterations)

  def single_fn(h_l):
    return jax.jit(lambda th: body_model.ctrl_solution(body, nominal, h_l, th, **kw).l_ref)

  thetas_np = np.asarray(scenarios.random_postures(jax.random.PRNGKey(args.seed), body, 64))
  devices = [jax.devices("cpu")[0]] + ([dev] if dev.platform != "cpu" else [])
  print("\nsingle solve (unbatched, after warm-up)")
  print(f"{'model':<7} {'device':<28} {'compile s':>9} {'median ms':>10} {'p90 ms':>8} "
        f"{'min ms':>8}")
  for d in devices:
    with jax.default_device(d):
      thetas = jax.device_put(thetas_np, d)
      for name, h in (("mae", mae.h_l(jax.device_put(model, d))),
                      ("exact", body_model.analytic_h_l(body, jax.device_put(nominal, d)))):
        r = time_single(single_fn(h), thetas, args.calls)
        r.update(model=name, device=f"{d.platform}:{d.device_kind}")
        out["single"].append(r)
        print(f"{name:<7} {r['device']:<28} {r['compile_s']:>9.1f} {r['median_ms']:>10.3f} "
              f"{r['p90_ms']:>8.3f} {r['min_ms']:>8.3f}", flush=True)
  cpu_mae = next(r for r in out["single"] if r["model"] == "mae" and r["device"].startswith("cpu"))
  cpu_exact = next(r for r in out["single"] if r["model"] == "exact"
                   and r["device"].startswith("cpu"))
  out["cpu_single_median_ms"] = cpu_mae["median_ms"]
  out["cpu_mae_over_exact"] = cpu_mae["median_ms"] / cpu_exact["median_ms"]
  print(f"CPU single MAE solve: {cpu_mae['median_ms']:.3f} ms median = "
        f"{cpu_mae['median_ms'] / CONTROL_PERIOD_MS:.1%} of the {CONTROL_PERIOD_MS:g} ms "
        f"control period; {out['cpu_mae_over_exact']:.2f}× the exact-model solve")

  print(f"\nbatched solve (mae.batch_ctrl) on {dev.platform}:{dev.device_kind}")
  print(f"{'batch':>7} {'compile s':>9} {'wall s':>9} {'solves/s':>10}")
  for b in args.batches:
    th = scenarios.random_postures(jax.random.PRNGKey(args.seed + 1), body, b)
    t0 = time.perf_counter()
    jax.block_until_ready(mae.batch_ctrl(model, body, nominal, th, **kw))
    compile_s = time.perf_counter() - t0
    walls = []
    for _ in range(args.repeats):
      t = time.perf_counter()
      jax.block_until_ready(mae.batch_ctrl(model, body, nominal, th, **kw))
      walls.append(time.perf_counter() - t)
    r = {"batch": b, "compile_s": compile_s, "wall_s": min(walls), "solves_per_s": b / min(walls)}
    out["batched"].append(r)
    print(f"{b:>7} {compile_s:>9.1f} {r['wall_s']:>9.4f} {r['solves_per_s']:>10.3g}", flush=True)
  best = max(out["batched"], key=lambda r: r["solves_per_s"])
  out["best_batched"] = best
  out["best_batched_over_single"] = best["solves_per_s"] * cpu_mae["median_ms"] / 1e3
  print(f"best: {best['solves_per_s']:.3g} solves/s at batch {best['batch']} = "
        f"{out['best_batched_over_single']:.0f}× one-at-a-time CPU solves")
  if args.json:
    pathlib.Path(args.json).write_text(json.dumps(out, indent=1, default=float))
    print(f"results written to {args.json}")
  return out


if __name__ == "__main__":
  main()
