#!/usr/bin/env python
"""Where one physics step's time goes: the MJX stages of ``physics_step``, batched.

Each part runs as its own compiled program, ``vmap`` over ``--batch`` postures of
``lax.scan`` over ``--steps`` calls, on the current JAX device:

* ``full_step``: :func:`mjx_musc.sim.simulate.physics_step` (muscle units, friction, soft
  limits, the push, Euler) — the baseline every other row is a share of;
* ``full_step_unroll4``: the same scan unrolled by 4 (does XLA gain from seeing several
  steps at once?);
* ``kinematics``, ``kinematics+com``, ``kinematics+com+crb+factor_m``,
  ``kinematics+tendon`` (the spatial tendons' lengths and Jacobians, the wrap included),
  ``fwd_position`` and ``fwd_position+fwd_velocity``: the stages MJX runs, each on its own;
* ``noop``: the harness alone (each partial row reduces its output to a scalar fed back
  into ``qpos`` so that XLA can neither hoist nor drop it; the partial rows include that
  reduction, the ``full_step`` rows do not).

Prints µs per step of the batch and each row's share of ``full_step``, and writes
``--json``. XLA flags and ``MJX_MUSC_MATMUL_PRECISION`` are read from the environment: run
the script once per setting to compare them (the ratio column is against the ``full_step``
of the same process).

Examples::

  python benchmarks/step_breakdown.py --batch 256 --steps 50          # this CPU
  python benchmarks/step_breakdown.py --batch 65536 --steps 100 --json out.json   # a GPU
"""

from __future__ import annotations

import argparse
import concurrent.futures
import os
import pathlib
import sys
import time
from typing import Any, Callable

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from a checkout without installing
  sys.path.insert(0, str(ROOT))

from benchmarks.common import cpu_name, package_versions, write_results  # noqa: E402

PARTS = ("full_step", "full_step_unroll4", "noop", "kinematics", "kinematics+com",
         "kinematics+com+crb+factor_m", "kinematics+tendon", "fwd_position",
         "fwd_position+fwd_velocity")


def _parse(argv: list[str] | None) -> argparse.Namespace:
  p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
  p.add_argument("--batch", type=int, default=256, help="postures per program (default 256)")
  p.add_argument("--steps", type=int, default=50, help="steps per program (default 50)")
  p.add_argument("--parts", nargs="+", choices=PARTS, default=list(PARTS),
                 help="the rows to time (default: all)")
  p.add_argument("--repeats", type=int, default=3, help="timed calls per row (best kept)")
  p.add_argument("--json", type=str, default=None, help="write the results to this file")
  args = p.parse_args(argv)
  if args.batch < 1 or args.steps < 1 or args.repeats < 1:
    p.error("--batch, --steps and --repeats must be >= 1")
  return args


def programs(body: Any, spec: Any, steps: int) -> dict[str, Callable[..., Any]]:
  """Each part as ``f(data, params, scenario) -> scalar`` for one posture."""
  import jax
  import jax.numpy as jnp
  from mujoco import mjx
  from mujoco.mjx._src import smooth

  from mjx_musc.sim import simulate

  model = body.mjx_model
  n = len(spec.body.tendon_ids)

  def full(unroll: int) -> Callable[..., Any]:
    def run(d, p, s):
      def f(c, i):
        d, l = c
        d, l, _ = simulate.physics_step(model, spec, p, s, d, l, l, i * spec.dt)
        return (d, l), None
      (d, l), _ = jax.lax.scan(f, (d, jnp.full((n,), 0.2)), jnp.arange(steps), unroll=unroll)
      return d.qpos.sum() + l.sum()
    return run

  def part(stage: Callable[[Any], Any]) -> Callable[..., Any]:
    def run(d, p, s):
      def f(d, i):
        total = jax.tree.reduce(lambda a, b: a + jnp.sum(b), jax.tree.leaves(stage(d)), 0.0)
        return d.replace(qpos=d.qpos + 1e-6 * jnp.tanh(total)), None
      return jax.lax.scan(f, d, jnp.arange(steps))[0].qpos.sum()
    return run

  kin = lambda d: mjx.kinematics(model, d)
  com = lambda d: mjx.com_pos(model, kin(d))
  return {
      "full_step": full(1),
      "full_step_unroll4": full(4),
      "noop": part(lambda d: d),
      "kinematics": part(kin),
      "kinematics+com": part(com),
      "kinematics+com+crb+factor_m": part(
          lambda d: smooth.factor_m(model, smooth.crb(model, com(d)))),
      "kinematics+tendon": part(lambda d: mjx.tendon(model, com(d))),
      "fwd_position": part(lambda d: mjx.fwd_position(model, d)),
      "fwd_position+fwd_velocity": part(
          lambda d: mjx.fwd_velocity(model, mjx.fwd_position(model, d))),
  }


def main(argv: list[str] | None = None) -> dict[str, Any]:
  args = _parse(argv)
  import jax
  import jax.numpy as jnp

  import mjx_musc as mm
  from mjx_musc import runtime
  from mjx_musc.model import scenarios

  runtime.configure()  # full-precision float32 matmuls, as every mjx-musc run
  body = mm.load_body()
  params = mm.sim_params(body)
  spec = mm.rollout_spec(body, 5)
  scen = scenarios.random_push_scenarios(jax.random.PRNGKey(0), body, params, args.batch, 5,
                                         max_force=50.0)
  pb = mm.broadcast_params(params, args.batch)
  d0 = mm.initial_data(body)
  data = jax.vmap(lambda q: d0.replace(qpos=q))(jnp.asarray(scen.qpos0, jnp.float32))
  progs = {k: v for k, v in programs(body, spec, args.steps).items() if k in args.parts}

  def compile_one(item):
    name, fn = item
    t0 = time.perf_counter()
    compiled = jax.jit(jax.vmap(fn)).lower(data, pb, scen).compile()
    return name, compiled, time.perf_counter() - t0

  # The compiles run concurrently (XLA releases the GIL).
  with concurrent.futures.ThreadPoolExecutor(max(1, min(len(progs), os.cpu_count() or 1))) as ex:
    compiled = list(ex.map(compile_one, progs.items()))
  rows = []
  for name, c, compile_s in compiled:
    jax.block_until_ready(c(data, pb, scen))
    walls = []
    for _ in range(args.repeats):
      t0 = time.perf_counter()
      jax.block_until_ready(c(data, pb, scen))
      walls.append(time.perf_counter() - t0)
    wall = min(walls)
    rows.append({"part": name, "compile_s": compile_s, "wall_s": wall,
                 "us_per_step": wall / args.steps * 1e6,
                 "steps_per_s": args.batch * args.steps / wall})
  base = next((r["us_per_step"] for r in rows if r["part"] == "full_step"), None)
  dev = jax.devices()[0]
  print(f"{dev.device_kind} ({dev.platform}), batch {args.batch}, {args.steps} steps, "
        f"XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}, matmul precision "
        f"{runtime.default_matmul_precision()}")
  print(f"{'part':30s} {'compile s':>9s} {'us/step':>10s} {'steps/s':>10s} {'/full_step':>10s}")
  for r in rows:
    r["ratio_to_full_step"] = None if base is None else r["us_per_step"] / base
    ratio = "" if base is None else f"{r['ratio_to_full_step']:.2f}"
    print(f"{r['part']:30s} {r['compile_s']:9.1f} {r['us_per_step']:10.1f} "
          f"{r['steps_per_s']:10.3e} {ratio:>10s}")
  results = {"device": dev.device_kind, "platform": dev.platform, "cpu": cpu_name(),
             "batch": args.batch, "steps": args.steps,
             "xla_flags": os.environ.get("XLA_FLAGS", ""),
             "matmul_precision": runtime.default_matmul_precision(), "rows": rows,
             "versions": package_versions()}
  if args.json:
    write_results(args.json, results)
  return results


if __name__ == "__main__":
  main()
