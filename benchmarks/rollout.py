#!/usr/bin/env python
"""Physics steps/s of closed-loop batched rollouts: MJX on the JAX device vs C MuJoCo.

Both run the same muscle-unit law and low-level controller (docs/design.md §2–3) on random push
scenarios (:func:`mjx_musc.model.scenarios.random_push_scenarios`, default realism):

* MJX: :func:`mjx_musc.batch_rollout` (one jitted ``vmap(scan)``) for each batch size on
  the current JAX device. The program is compiled ahead of time (compile time reported
  separately), run once to warm up, then timed.
* C baseline: :class:`mjx_musc.sim.reference.BatchReference`, a persistent
  ``mujoco.batch.Batch`` on all CPU cores (``os.cpu_count()``, and any ``--cpu-threads``)
  with the control law compiled into ``mj_step`` (in NumPy between physics steps where the
  host has no C compiler; the device column says which) and load-cell noise from a NumPy
  generator.

Physics steps/s = batch × physics steps per rollout / wall seconds. A batch that does not
fit in memory (XLA's memory analysis against the device's free memory, or an
out-of-memory error) is reported and the larger ones are skipped.

Examples::

  python benchmarks/rollout.py                                  # batches 1 … 65536, 1 s
  python benchmarks/rollout.py --batches 1 16 --keyframes 2     # small CPU check
  python benchmarks/rollout.py --cpu-threads 2 --json out.json
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import pathlib
import sys
import time
from typing import Any

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from a checkout without installing
  sys.path.insert(0, str(ROOT))

from benchmarks.common import cpu_name as _cpu_name  # noqa: E402
from benchmarks.common import is_oom as _is_oom  # noqa: E402
from benchmarks.common import package_versions, write_results  # noqa: E402

DEFAULT_BATCHES = [4 ** k for k in range(9)]  # 1 … 65536
# C saturates at a few hundred simulations per thread: powers of 4 up to 512 per core
# (at most 4096), so the default stays short on small machines.
DEFAULT_CPU_BATCHES = [4 ** k for k in range(7) if 4 ** k <= 512 * (os.cpu_count() or 1)]


@dataclasses.dataclass
class Result:
  """One timed configuration.

  Attributes:
    impl: ``"mjx"`` or ``"c"``.
    device: where it ran (JAX device, or the CPU and thread count).
    batch: scenarios per rollout call.
    threads: CPU threads of the C baseline (``None`` for MJX).
    status: ``"ok"``, or why it was skipped.
    compile_s: MJX compile time, s.
    wall_s: best wall time of one rollout call, s.
    walls_s: every timed call, s.
    steps_per_s: ``batch × physics_steps / wall_s``.
    nonfinite: scenarios whose recording holds NaN/inf (MJX).
  """

  impl: str
  device: str
  batch: int
  threads: int | None = None
  status: str = "ok"
  compile_s: float | None = None
  wall_s: float | None = None
  walls_s: list[float] = dataclasses.field(default_factory=list)
  steps_per_s: float | None = None
  nonfinite: int | None = None


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
  p = argparse.ArgumentParser(
      description="Physics steps/s of mjx_musc.batch_rollout (MJX, current JAX device) "
                  "vs the same control law in C MuJoCo (mujoco.batch on all CPU cores).")
  p.add_argument("--batches", type=int, nargs="+", default=DEFAULT_BATCHES,
                 help="MJX batch sizes (default: powers of 4, 1 … 65536)")
  p.add_argument("--keyframes", type=int, default=5,
                 help="keyframes per rollout (0.2 s each; default 5 = 1 s = 500 physics "
                      "steps)")
  p.add_argument("--cpu-batches", type=int, nargs="+", default=DEFAULT_CPU_BATCHES,
                 help="C baseline batch sizes (default: powers of 4 from 1 up to "
                      "512 × os.cpu_count(), at most 4096; here "
                      f"{DEFAULT_CPU_BATCHES[-1]})")
  p.add_argument("--cpu-threads", type=int, nargs="*", default=[],
                 help="extra C thread counts besides os.cpu_count() (e.g. 2)")
  p.add_argument("--repeats", type=int, default=3,
                 help="timed calls per configuration (the best is reported; default 3)")
  p.add_argument("--max-seconds", type=float, default=30.0,
                 help="stop repeating a configuration once its timed calls took this "
                      "long (at least one call; default 30)")
  p.add_argument("--max-force", type=float, default=50.0,
                 help="largest random push, N (default 50)")
  p.add_argument("--seed", type=int, default=0, help="scenario seed")
  p.add_argument("--no-mjx", action="store_true", help="skip the MJX runs")
  p.add_argument("--no-cpu", action="store_true", help="skip the C baseline")
  p.add_argument("--compile-cache", type=str, default=None,
                 help="JAX persistent compilation cache directory (default: none, so "
                      "compile times are honest)")
  p.add_argument("--json", type=str, default=None, help="write the results to this file")
  args = p.parse_args(argv)
  for name in ("batches", "cpu_batches", "cpu_threads"):
    if any(v < 1 for v in getattr(args, name)):
      p.error(f"--{name.replace('_', '-')} values must be >= 1")
  if args.keyframes < 1 or args.repeats < 1:
    p.error("--keyframes and --repeats must be >= 1")
  return args






def _free_bytes(device: Any) -> int | None:
  """Free memory of a JAX device (host RAM for CPU devices), or None if unknown."""
  if device.platform != "cpu":
    try:
      stats = device.memory_stats() or {}
    except Exception:  # noqa: BLE001 - backends without memory stats
      stats = {}
    if "bytes_limit" in stats:
      return int(stats["bytes_limit"]) - int(stats.get("bytes_in_use", 0))
    return None
  try:
    for line in pathlib.Path("/proc/meminfo").read_text().splitlines():
      if line.startswith("MemAvailable:"):
        return int(line.split()[1]) * 1024
  except OSError:
    pass
  try:
    return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
  except (ValueError, OSError, AttributeError):
    return None




def _time_calls(fn, repeats: int, max_seconds: float) -> list[float]:
  walls: list[float] = []
  while len(walls) < repeats and (not walls or sum(walls) < max_seconds):
    t0 = time.perf_counter()
    fn()
    walls.append(time.perf_counter() - t0)
  return walls


def _mjx_one(args, jitted, model, data0, params, scen_all, spec, b: int, dev,
             res: Result) -> str | None:
  """Compile and time one MJX batch into ``res``; return why larger ones must be skipped."""
  import jax

  import mjx_musc as mm
  from mjx_musc.sim import simulate

  canon = getattr(simulate, "canonical_floats", lambda tree: tree)  # as batch_rollout does
  try:
    # Placed as batch_rollout_chunks places a chunk on dev (uncommitted on the default
    # device): the library's program for these shapes, not a second one (design §6.8).
    place = getattr(simulate, "place_rows", None)
    if place is not None:
      rows = simulate.chunk_sharding([dev])
      # With rows None: committed leaves via the host, then all on the device, uncommitted.
      put = lambda tree: jax.block_until_ready(
          jax.device_put(place(tree, rows)) if rows is None else place(tree, rows))
    else:  # an older mjx_musc
      put = lambda tree: jax.device_put(tree, dev)
    sc = put(canon(jax.tree.map(lambda x: x[:b], scen_all)))
    pb = put(canon(mm.broadcast_params(params, b)))
    t0 = time.perf_counter()
    if jitted is not None:
      compiled = jitted.lower(model, data0, pb, sc, spec).compile()
      res.compile_s = time.perf_counter() - t0
      need = None
      try:
        ma = compiled.memory_analysis()
        need = (ma.argument_size_in_bytes + ma.output_size_in_bytes
                + ma.temp_size_in_bytes - ma.alias_size_in_bytes)
      except Exception:  # noqa: BLE001 - not every backend reports it
        pass
      free = _free_bytes(dev)
      if need is not None and free is not None and need > 0.9 * free:
        res.status = f"does not fit: needs {need / 2**30:.2f} GiB, {free / 2**30:.2f} free"
        return f"batch {b} did not fit"
      call = lambda: jax.block_until_ready(compiled(model, data0, pb, sc))
      out = call()  # warm-up
    else:  # no AOT API: the first call's excess over a timed call is the compile
      out = jax.block_until_ready(mm.batch_rollout(model, data0, pb, sc, spec))
      first = time.perf_counter() - t0
      call = lambda: jax.block_until_ready(mm.batch_rollout(model, data0, pb, sc, spec))
    res.nonfinite = int(len(simulate.find_nonfinite(out)[0]))
    del out
    res.walls_s = _time_calls(call, args.repeats, args.max_seconds)
    if jitted is None:
      res.compile_s = max(first - min(res.walls_s), 0.0)
    res.wall_s = min(res.walls_s)
    res.steps_per_s = b * spec.physics_steps / res.wall_s
  except Exception as err:  # noqa: BLE001 - out of memory is a result, the rest raises
    if not _is_oom(err):
      raise
    res.status = f"out of memory ({type(err).__name__})"
    return f"batch {b} ran out of memory"
  return None


def run_mjx(args, body, params, scen_all, spec) -> list[Result]:
  """Time :func:`mjx_musc.batch_rollout` for every ``--batches`` size."""
  import jax

  import mjx_musc as mm
  from mjx_musc.sim import simulate

  dev = jax.devices()[0]
  jitted = getattr(simulate, "batch_rollout_jit", None)
  if not hasattr(jitted, "lower"):
    jitted = simulate.batch_rollout if hasattr(simulate.batch_rollout, "lower") else None
  model, data0 = body.mjx_model, mm.initial_data(body)
  results: list[Result] = []
  stop = None
  for b in args.batches:
    res = Result(impl="mjx", device=f"{dev.platform}:{dev.device_kind}", batch=b)
    results.append(res)
    if stop:
      res.status = f"skipped ({stop})"
    else:
      stop = _mjx_one(args, jitted, model, data0, params, scen_all, spec, b, dev, res)
    _print_row(res)
  return results


def run_c(args, body, params, scen_all, spec) -> list[Result]:
  """Time :class:`mjx_musc.sim.reference.BatchReference` for every thread count and batch."""
  import jax
  import numpy as np

  from mjx_musc.sim import reference, rollouts

  scen_np = jax.tree.map(np.asarray, scen_all)
  params_np = jax.tree.map(np.asarray, params)
  steps = spec.physics_steps
  threads = []
  for t in [os.cpu_count() or 1] + list(args.cpu_threads):
    if t not in threads:
      threads.append(t)
  results: list[Result] = []
  for nthread in threads:
    stop = None
    for b in args.cpu_batches:
      # the muscle law compiled into mj_step, or in NumPy where the host has no C compiler
      res = Result(impl="c", device=f"cpu:{_cpu_name()} ({rollouts.c_law()[0]} law)", batch=b,
                   threads=nthread)
      results.append(res)
      if stop:
        res.status = f"skipped ({stop})"
      else:
        try:
          ref = reference.BatchReference(body, b, nthread=nthread, noise="numpy",
                                         seed=args.seed)
          sc = jax.tree.map(lambda x: x[:b], scen_np)
          res.walls_s = _time_calls(lambda: ref.rollout(params_np, sc, spec),
                                    args.repeats, args.max_seconds)
          del ref
          res.wall_s = min(res.walls_s)
          res.steps_per_s = b * steps / res.wall_s
        except MemoryError:
          res.status = "out of memory"
          stop = f"batch {b} ran out of memory"
      _print_row(res)
  return results


HEADER = (f"{'impl':<5} {'device':<34} {'batch':>6} {'threads':>7} {'compile s':>9} "
          f"{'wall s':>9} {'steps/s':>10}  status")


def _fmt(v: float | None, spec: str) -> str:
  return "-" if v is None else format(v, spec)


def _print_row(r: Result) -> None:
  print(f"{r.impl:<5} {r.device[:34]:<34} {r.batch:>6} {_fmt(r.threads, 'd'):>7} "
        f"{_fmt(r.compile_s, '.2f'):>9} {_fmt(r.wall_s, '.4f'):>9} "
        f"{_fmt(r.steps_per_s, '.3g'):>10}  {r.status}", flush=True)


def main(argv: list[str] | None = None) -> dict[str, Any]:
  """Run the benchmark; print the table; return (and optionally write) the results."""
  args = parse_args(argv)
  from mjx_musc import runtime

  runtime.configure()  # full-precision float32 matmuls, as every mjx-musc run
  import jax

  if args.compile_cache:
    jax.config.update("jax_compilation_cache_dir", args.compile_cache)
  import mujoco

  import mjx_musc as mm
  from mjx_musc.model import scenarios

  devices = jax.devices()
  print(f"jax.devices(): {devices}")
  print(f"device kind: {devices[0].device_kind} (platform {devices[0].platform}); "
        f"CPU: {_cpu_name()}, os.cpu_count() = {os.cpu_count()}")
  versions = package_versions(("jax", "jaxlib", "mujoco", "mujoco-mjx", "numpy"))
  print("versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()))

  body = mm.load_body()
  params = mm.sim_params(body)  # default realism
  spec = mm.rollout_spec(body, args.keyframes)
  n_max = max(([] if args.no_mjx else args.batches) + ([] if args.no_cpu else args.cpu_batches)
              + [1])
  t0 = time.perf_counter()
  scen_all = scenarios.random_push_scenarios(jax.random.PRNGKey(args.seed), body, params,
                                             n_max, args.keyframes, max_force=args.max_force)
  scen_all = jax.block_until_ready(scen_all)
  print(f"{n_max} random push scenarios ({args.keyframes} keyframes = {spec.duration:.1f} s "
        f"= {spec.physics_steps} physics steps each) built in "
        f"{time.perf_counter() - t0:.1f} s\n")
  print(HEADER)
  results: list[Result] = []
  if not args.no_mjx:
    results += run_mjx(args, body, params, scen_all, spec)
  if not args.no_cpu:
    results += run_c(args, body, params, scen_all, spec)

  def best(impl: str, threads: int | None = None) -> Result | None:
    ok = [r for r in results if r.impl == impl and r.steps_per_s is not None
          and (threads is None or r.threads == threads)]
    return max(ok, key=lambda r: r.steps_per_s) if ok else None

  best_mjx, best_c = best("mjx"), best("c", os.cpu_count() or 1)
  ratio = None
  print()
  if best_mjx and best_c:
    ratio = best_mjx.steps_per_s / best_c.steps_per_s
    print(f"best MJX / C baseline ({best_c.threads} threads): {ratio:.3g}  "
          f"(MJX {best_mjx.steps_per_s:.3g} steps/s at batch {best_mjx.batch} on "
          f"{best_mjx.device}; C {best_c.steps_per_s:.3g} steps/s at batch {best_c.batch})")
  out = dict(
      meta=dict(devices=[str(d) for d in devices], device_kind=devices[0].device_kind,
                platform=devices[0].platform, cpu=_cpu_name(), cpu_count=os.cpu_count(),
                versions=versions, keyframes=args.keyframes,
                physics_steps=spec.physics_steps, dt=spec.dt, n_muscles=body.n_muscles,
                mujoco_version=mujoco.__version__, seed=args.seed,
                max_force=args.max_force, argv=list(sys.argv[1:] if argv is None else argv),
                time=time.strftime("%Y-%m-%dT%H:%M:%S%z")),
      results=[dataclasses.asdict(r) for r in results],
      best_mjx=dataclasses.asdict(best_mjx) if best_mjx else None,
      best_c=dataclasses.asdict(best_c) if best_c else None,
      ratio_best_mjx_to_c=ratio)
  if args.json:
    write_results(args.json, out)
  return out


if __name__ == "__main__":
  main()
