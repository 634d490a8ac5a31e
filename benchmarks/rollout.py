#!/usr/bin/env python
"""Physics steps/s of closed-loop batched rollouts: MJX on the JAX device vs C MuJoCo.

Both run the same muscle-unit law and low-level controller (docs/design.md §2–3) on random push
scenarios (:func:`mjx_musc.model.scenarios.random_push_scenarios`, default realism):

* MJX: :func:`mjx_musc.batch_rollout` (one jitted ``vmap(scan)``) for each batch size on
  the current JAX device. Each batch size's program is lowered ahead of time from the
  scenarios' shapes (:func:`jax.eval_shape`), and the programs compile in worker threads
  (XLA releases the GIL) while the scenarios are built — one compile per batch size, its
  own lower + compile wall time reported separately (``compile_s``; concurrent with the
  others and with the scenario build: ``meta.mjx_compile``) — then each is run once to
  warm up and timed.
* C baseline: :class:`mjx_musc.sim.reference.BatchReference`, a persistent
  ``mujoco.batch.Batch`` on all CPU cores (``os.cpu_count()``, and any ``--cpu-threads``)
  with the control law compiled into ``mj_step`` (in NumPy between physics steps where the
  host has no C compiler; the device column says which) and load-cell noise from a NumPy
  generator.

The scenarios are built once, for the largest batch of either engine, and every batch size
runs the first ``batch`` of them (``meta.scenarios_s``: the build's wall time).

Physics steps/s = batch × physics steps per rollout / wall seconds. A batch that does not
fit in memory (XLA's memory analysis against the device's free memory, or an
out-of-memory error) is reported and the larger ones are skipped.

Examples::

  python benchmarks/rollout.py                                  # batches 1 … 65536, 1 s
  python benchmarks/rollout.py --batches 1 16 --keyframes 2     # small CPU check
  python benchmarks/rollout.py --cpu-threads 2 --json out.json
  python benchmarks/rollout.py --batches 256 1024 --no-cpu --wrap-compare   # the wrap's cost

``--wrap-compare`` adds the cost of the project's robust tendon wrap
(:mod:`mjx_musc.sim.wrap`): the same rollout program traced once with it and once with
MJX's own ``wrap_circle``, timed alternately on the same inputs, their steps/s ratio
(goal: robust ≥ 0.9 × MJX's own; ``wrap_compare`` in the JSON).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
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
    compile_s: MJX lower + compile wall time of this batch size's program, s (the
      compiles run concurrently: ``meta.mjx_compile``).
    lower_s: the lowering (tracing) part of ``compile_s``, s.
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
  lower_s: float | None = None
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
  p.add_argument("--wrap-compare", action="store_true",
                 help="also time MJX with MJX's own wrap_circle against the project's robust "
                      "one (mjx_musc.sim.wrap), alternating, same inputs: the fix's cost")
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


def _rows_sds(tree: Any, rows: int, sharding: Any) -> Any:
  """``ShapeDtypeStruct`` leaves of ``rows`` rows from a one-row abstract tree (dtypes and
  weak types as given), placed by ``sharding`` (``None``: uncommitted)."""
  import jax

  return jax.tree.map(lambda x: jax.ShapeDtypeStruct((rows,) + tuple(x.shape[1:]), x.dtype,
                                                     sharding=sharding,
                                                     weak_type=x.weak_type), tree)


def _lower_and_compile(jitted: Any, args: tuple[Any, ...]) -> dict[str, Any]:
  """Lower (trace) and compile one program, timed (run in a worker thread: the tracing
  shares the GIL with the other threads, XLA's compile releases it)."""
  t0 = time.perf_counter()
  lowered = jitted.lower(*args)
  t1 = time.perf_counter()
  compiled = lowered.compile()
  t2 = time.perf_counter()
  return {"compiled": compiled, "lower_s": t1 - t0, "compile_s": t2 - t1, "end": t2}


class MjxPrograms:
  """Every ``--batches`` size's rollout program, compiled once, ahead of time.

  :meth:`start` hands each program's lowering and XLA compile to a worker thread, from the
  scenarios' shapes (no scenario needs to exist yet), so they run concurrently with each
  other and with the scenario build that follows (on the H200 the three programs took
  ≈ 24 s each one after the other, and the 65 536 scenarios 28.8 s). The inputs are placed
  as :func:`mjx_musc.sim.simulate.batch_rollout_chunks` places a chunk on ``dev``
  (uncommitted on the default device): the library's program for these shapes, not a
  second one (docs/design.md §6.8).
  """

  def __init__(self, body: Any, params: Any, spec: Any, batches: list[int],
               keyframes: int, max_force: float) -> None:
    import jax

    import mjx_musc as mm
    from mjx_musc.model import scenarios
    from mjx_musc.sim import simulate

    self.dev = jax.devices()[0]
    self.jitted = simulate.batch_rollout_jit
    self.model, self.data0, self.spec = body.mjx_model, mm.initial_data(body), spec
    self.canon = simulate.canonical_floats  # as batch_rollout
    place, rows = simulate.place_rows, simulate.chunk_sharding([self.dev])
    # With rows None: committed leaves via the host, then all on the device, uncommitted.
    self.put = lambda tree: jax.block_until_ready(
        jax.device_put(place(tree, rows)) if rows is None else place(tree, rows))
    self.sharding = rows
    self.batches = list(batches)
    self.futures: dict[int, concurrent.futures.Future] = {}
    self.pool: concurrent.futures.ThreadPoolExecutor | None = None
    self.workers: int | None = None
    self.shapes_s = 0.0
    self.t_start = time.perf_counter()
    self._body, self._params = body, params
    self._keyframes, self._max_force = keyframes, max_force
    self._scenarios = scenarios

  def start(self) -> MjxPrograms:
    """Start every batch size's lowering and compile in a worker thread."""
    import jax

    import mjx_musc as mm

    t0 = time.perf_counter()
    # One row of the timed inputs, abstract: tracing only (the scenario build reuses the
    # traced posture-command and push programs), no compile, no device memory.
    one_s = jax.eval_shape(lambda k: self.canon(self._scenarios.random_push_scenarios(
        k, self._body, self._params, 1, self._keyframes, max_force=self._max_force)),
        jax.random.PRNGKey(0))
    one_p = jax.eval_shape(lambda q: self.canon(mm.broadcast_params(q, 1)), self._params)
    self.shapes_s = time.perf_counter() - t0
    self.workers = max(1, min(len(self.batches), os.cpu_count() or 1))
    self.pool = concurrent.futures.ThreadPoolExecutor(max_workers=self.workers,
                                                      thread_name_prefix="xla-compile")
    for b in dict.fromkeys(self.batches):
      self.futures[b] = self.pool.submit(
          _lower_and_compile, self.jitted,
          (self.model, self.data0, _rows_sds(one_p, b, self.sharding),
           _rows_sds(one_s, b, self.sharding), self.spec))
    return self

  def summary(self) -> dict[str, Any]:
    """How the programs were compiled (``meta.mjx_compile``)."""
    done = [f.result()["end"] for f in self.futures.values()
            if f.done() and not f.cancelled() and f.exception() is None]
    return {"mode": ("ahead of time: lowered and compiled in worker threads, concurrently "
                     "with each other and with the scenario build"),
            "threads": self.workers, "programs": len(self.futures),
            "shapes_s": self.shapes_s,
            "wall_s": (max(done) - self.t_start) if done else None}

  def close(self) -> None:
    if self.pool is not None:
      self.pool.shutdown(wait=True)


def _mjx_one(args, progs: MjxPrograms, params, scen_all, b: int, res: Result) -> str | None:
  """Time one MJX batch (its program from ``progs``) into ``res``; return why larger ones
  must be skipped."""
  import jax

  import mjx_musc as mm
  from mjx_musc.sim import simulate

  model, data0, spec = progs.model, progs.data0, progs.spec
  try:
    sc = progs.put(progs.canon(jax.tree.map(lambda x: x[:b], scen_all)))
    pb = progs.put(progs.canon(mm.broadcast_params(params, b)))
    done = progs.futures[b].result()
    compiled = done["compiled"]
    res.lower_s = done["lower_s"]
    res.compile_s = done["lower_s"] + done["compile_s"]
    need = None
    try:
      ma = compiled.memory_analysis()
      need = (ma.argument_size_in_bytes + ma.output_size_in_bytes
              + ma.temp_size_in_bytes - ma.alias_size_in_bytes)
    except Exception:  # noqa: BLE001 - not every backend reports it
      pass
    free = _free_bytes(progs.dev)
    if need is not None and free is not None and need > 0.9 * free:
      res.status = f"does not fit: needs {need / 2**30:.2f} GiB, {free / 2**30:.2f} free"
      return f"batch {b} did not fit"
    call = lambda: jax.block_until_ready(compiled(model, data0, pb, sc))
    out = call()  # warm-up
    res.nonfinite = int(len(simulate.find_nonfinite(out)[0]))
    del out
    res.walls_s = _time_calls(call, args.repeats, args.max_seconds)
    res.wall_s = min(res.walls_s)
    res.steps_per_s = b * spec.physics_steps / res.wall_s
  except Exception as err:  # noqa: BLE001 - out of memory is a result, the rest raises
    if not _is_oom(err):
      raise
    res.status = f"out of memory ({type(err).__name__})"
    return f"batch {b} ran out of memory"
  return None


def run_mjx(args, progs: MjxPrograms, params, scen_all) -> list[Result]:
  """Time :func:`mjx_musc.batch_rollout` for every ``--batches`` size (the programs of
  ``progs``; started with :meth:`MjxPrograms.start` before the scenarios were built)."""
  dev = progs.dev
  # Every compile ends before the first timed call: a timing never shares the host's
  # cores with an XLA compile (on the 2-core CPU a rollout timed during another batch's
  # compile ran 3.6x slower).
  concurrent.futures.wait(list(progs.futures.values()))
  results: list[Result] = []
  stop = None
  for b in args.batches:
    res = Result(impl="mjx", device=f"{dev.platform}:{dev.device_kind}", batch=b)
    results.append(res)
    if stop:
      res.status = f"skipped ({stop})"
    else:
      stop = _mjx_one(args, progs, params, scen_all, b, res)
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


def wrap_compare(args, progs: MjxPrograms, params, scen_all) -> list[dict[str, Any]]:
  """Steps/s of the rollout program traced with the robust wrap and with MJX's own
  (:func:`mjx_musc.sim.wrap.upstream`), for every ``--batches`` size: two fresh programs
  of :func:`mjx_musc.sim.simulate.batch_rollout_jit`'s function (a fresh ``jit``, so
  neither reuses the other's trace), timed alternately ``2 × --repeats`` times on the same
  inputs; the ratio of the best calls."""
  import jax

  import mjx_musc as mm
  from mjx_musc.sim import simulate, wrap

  fun = simulate.batch_rollout_jit.__wrapped__
  rows = []
  for b in args.batches:
    sc = progs.put(progs.canon(jax.tree.map(lambda x: x[:b], scen_all)))
    pb = progs.put(progs.canon(mm.broadcast_params(params, b)))
    calls = {}
    for name in ("robust", "upstream"):
      jitted = jax.jit(fun, static_argnames=("spec",))
      t0 = time.perf_counter()
      with (wrap.upstream() if name == "upstream" else contextlib.nullcontext()):
        compiled = jitted.lower(progs.model, progs.data0, pb, sc, progs.spec).compile()
      compile_s = time.perf_counter() - t0
      calls[name] = (lambda c=compiled: jax.block_until_ready(
          c(progs.model, progs.data0, pb, sc)), compile_s)
      calls[name][0]()  # warm-up
    walls = {"robust": [], "upstream": []}
    for _ in range(args.repeats):
      for name in ("robust", "upstream"):
        walls[name] += _time_calls(calls[name][0], 1, args.max_seconds)
    steps = {k: b * progs.spec.physics_steps / min(v) for k, v in walls.items()}
    row = {"batch": b, "steps_per_s_robust": steps["robust"],
           "steps_per_s_upstream": steps["upstream"],
           "robust_over_upstream": steps["robust"] / steps["upstream"],
           "walls_s": walls, "compile_s": {k: v[1] for k, v in calls.items()}}
    rows.append(row)
    print(f"wrap: batch {b:>6}: robust {steps['robust']:.3g} steps/s, MJX's own "
          f"{steps['upstream']:.3g} steps/s: robust / own = {row['robust_over_upstream']:.3f}",
          flush=True)
  return rows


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
  progs = None
  if not args.no_mjx:  # lowered and compiled in worker threads during the build below
    progs = MjxPrograms(body, params, spec, args.batches, args.keyframes,
                        args.max_force).start()
    if progs.futures:
      print(f"{len(progs.futures)} MJX programs lowering and compiling in {progs.workers} "
            f"worker threads (the scenarios' shapes traced in {progs.shapes_s:.1f} s)",
            flush=True)
  t0 = time.perf_counter()
  # Built once, for the largest batch of either engine: every batch size runs the first
  # `batch` of these (one build, not one per batch size).
  scen_all = scenarios.random_push_scenarios(jax.random.PRNGKey(args.seed), body, params,
                                             n_max, args.keyframes, max_force=args.max_force)
  scen_all = jax.block_until_ready(scen_all)
  scenarios_s = time.perf_counter() - t0
  print(f"{n_max} random push scenarios ({args.keyframes} keyframes = {spec.duration:.1f} s "
        f"= {spec.physics_steps} physics steps each) built in {scenarios_s:.1f} s"
        + (" (the MJX programs compiling meanwhile)" if progs and progs.futures else "")
        + "\n")
  print(HEADER)
  results: list[Result] = []
  try:
    if progs is not None:
      results += run_mjx(args, progs, params, scen_all)
  finally:
    if progs is not None:
      progs.close()
  if progs is not None and progs.summary()["wall_s"] is not None:
    c = progs.summary()
    print(f"MJX programs: {c['programs']} compiled in {c['wall_s']:.1f} s of wall time from "
          "the first lowering (concurrently, during the scenario build)", flush=True)
  wrap_rows = (wrap_compare(args, progs, params, scen_all)
               if args.wrap_compare and progs is not None else None)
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
                max_force=args.max_force, scenarios=n_max, scenarios_s=scenarios_s,
                mjx_compile=progs.summary() if progs is not None else None,
                argv=list(sys.argv[1:] if argv is None else argv),
                time=time.strftime("%Y-%m-%dT%H:%M:%S%z")),
      results=[dataclasses.asdict(r) for r in results],
      best_mjx=dataclasses.asdict(best_mjx) if best_mjx else None,
      best_c=dataclasses.asdict(best_c) if best_c else None,
      ratio_best_mjx_to_c=ratio, wrap_compare=wrap_rows)
  if args.json:
    write_results(args.json, out)
  return out


if __name__ == "__main__":
  main()
