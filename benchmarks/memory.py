#!/usr/bin/env python
"""Device memory of the rollout programs against the horizon T and the batch B (docs/design.md §7).

For every ``(T, B)`` of the grid two programs of :mod:`mjx_musc.sim.simulate` are lowered and
compiled ahead of time (nothing runs): inputs are ``jax.ShapeDtypeStruct`` trees, so no
``B × T`` array is ever allocated.

* **whole**: the whole-horizon program (``simulate.WholeHorizonProgram``: ``_rollout_signals_jit``,
  or ``batch_rollout_jit`` when every signal is kept) — one ``vmap(scan)`` over
  all ``T`` keyframes — computing the signals ``--keep`` (default
  :data:`mjx_musc.protocol.teaching.TEACHING_SIGNALS`: the comparison runs its teachings and its
  reproductions through this one program and returns ``θ`` and the tensions of the
  reproductions; ``--keep theta tension`` gives a program that computes only those); what
  :func:`mjx_musc.sim.simulate.batch_rollout_chunks` runs without ``time_chunk``.
* **segment**: the time-chunked program ``_rollout_segment_jit`` of ``--time-chunk``
  keyframes (state carried on the device, the outputs gathered to the host after every
  segment); what ``batch_rollout_chunks(..., time_chunk=...)`` runs ``⌈T / time_chunk⌉``
  times per chunk (the comparison with ``experiment.time_chunk`` set). Skipped where ``T ≤ time_chunk`` (the whole program runs then). Its
  start program (``_rollout_start_jit``, one state per row) is small and not listed.

The rows are the comparison's reproduction rows (:func:`mjx_musc.protocol.teaching.motion_scenarios`
with silent pushes of the config's shape, the limiter off) on the main job's config, placed
on one device as ``batch_rollout_chunks`` places a chunk (``simulate.chunk_sharding``:
uncommitted on the default device), so the programs are the ones
``mjx-musc`` compiles (for one device). For each program XLA's
``compiled.memory_analysis()`` gives the argument, output, temporary and aliased bytes;
*total* = argument + output + temp − alias is the device memory one call needs. The
arguments hold the whole scenario — the ``(B, T, n)`` commands included — for both
programs, so the segmented program's memory still grows with ``T`` through them.

On a GPU (or with ``--measure on``) one call of the whole program at the grid's first
``(T, B)`` is also run on real rows (:func:`mjx_musc.model.scenarios.random_push_scenarios`, the
posture of row 0 repeated) before anything else is allocated, and
``device.memory_stats()['peak_bytes_in_use']`` minus the bytes in use before its inputs
were placed is compared with the analysis' total. The CPU backend reports no memory stats.

Examples::

  python benchmarks/memory.py --json memory_gpu.json                  # GPU, default grid
  python benchmarks/memory.py --horizons 70 700 --batches 1024 --time-chunk 70
  python benchmarks/memory.py --horizons 2 --batches 4 --time-chunk 1  # tiny CPU check
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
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

MIB = 2 ** 20


@dataclasses.dataclass
class Row:
  """One compiled program.

  Attributes:
    T: keyframes of the horizon.
    B: rollouts per call.
    program: ``"whole"`` or ``"segment"``.
    keyframes: keyframes one call covers (``T``, or the time chunk).
    calls: calls per chunk of ``B`` rollouts (``⌈T / time_chunk⌉`` for segments).
    status: ``"ok"``, or why it was skipped or failed.
    lower_s: tracing and lowering, s.
    compile_s: XLA compile, s.
    argument_bytes, output_bytes, temp_bytes, alias_bytes: ``memory_analysis()``.
    total_bytes: argument + output + temp − alias.
    xla_peak_bytes: ``memory_analysis().peak_memory_in_bytes`` where the backend gives it.
    generated_code_bytes: size of the compiled code.
  """

  T: int
  B: int
  program: str
  keyframes: int
  calls: int = 1
  status: str = "ok"
  lower_s: float | None = None
  compile_s: float | None = None
  argument_bytes: int | None = None
  output_bytes: int | None = None
  temp_bytes: int | None = None
  alias_bytes: int | None = None
  total_bytes: int | None = None
  xla_peak_bytes: int | None = None
  generated_code_bytes: int | None = None


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
  p = argparse.ArgumentParser(
      description="XLA memory analysis of the whole-horizon and the time-chunked rollout "
                  "programs over a grid of horizons T and batches B (lower + compile only).")
  p.add_argument("--horizons", type=int, nargs="+", default=[70, 700, 7000],
                 help="horizons T in keyframes of 0.2 s (default 70 700 7000: 14 s … 1400 s)")
  p.add_argument("--batches", type=int, nargs="+", default=[1024, 4096, 16384],
                 help="rollouts per call B (default 1024 4096 16384)")
  p.add_argument("--time-chunk", type=int, default=70,
                 help="keyframes per segment of the time-chunked program (default 70)")
  p.add_argument("--keep", nargs="+", default=None,
                 help="recording signals the programs compute (default: "
                      "mjx_musc.protocol.teaching.TEACHING_SIGNALS, what the comparison's rollout "
                      "program computes for teachings and reproductions alike; 'theta "
                      "tension' is the reproduction's returned subset)")
  p.add_argument("--programs", nargs="+", choices=("whole", "segment"),
                 default=["whole", "segment"], help="programs to compile (default both)")
  p.add_argument("--measure", choices=("auto", "on", "off"), default="auto",
                 help="run one call at the first (T, B) and read the device's peak memory "
                      "(auto: on a non-CPU device)")
  p.add_argument("--override", nargs="*", default=[], metavar="KEY=VALUE",
                 help="Hydra overrides of the main job's config (e.g. realism=off)")
  p.add_argument("--compile-cache", type=str, default=None,
                 help="JAX persistent compilation cache directory (default: none, so "
                      "compile times are honest)")
  p.add_argument("--json", type=str, default=None, help="write the results to this file")
  args = p.parse_args(argv)
  if min(args.horizons) < 1 or min(args.batches) < 1 or args.time_chunk < 1:
    p.error("--horizons, --batches and --time-chunk must be >= 1")
  return args








# ------------------------------------------------------------------------------ inputs


def load(overrides: list[str]) -> tuple[Any, Any]:
  """The main job's config and :class:`mjx_musc.runners.comparison.Setup` (exact body model: the
  body model does not enter the rollout programs)."""
  from mjx_musc.runners import comparison
  from mjx_musc.runners.registry import load_config

  cfg = load_config(["run.jax_cache_dir=null", "experiment.body_model=exact",
                     "experiment.n_teachings=1", *overrides])
  return cfg, comparison.load_setup(cfg)


def reproduction_row(cfg: Any, setup: Any, T: int) -> tuple[Any, Any]:
  """One reproduction row ``(params, scenario)`` of horizon ``T`` with the comparison's
  tree structure and dtypes (zero commands: only shapes are used)."""
  import jax
  import jax.numpy as jnp

  from mjx_musc.model import scenarios
  from mjx_musc.protocol import teaching
  from mjx_musc.runners import comparison
  from mjx_musc.sim import simulate

  body = setup.body
  n, nj = body.n_muscles, len(body.spec.joint_names)
  zeros = lambda *s: jnp.zeros(s, jnp.float32)
  original = teaching.Original(theta_ref=zeros(T, nj), l_ref=zeros(T, n), f_ref=zeros(T, n),
                               qpos0=scenarios.full_qpos(body, zeros(nj)), l0=zeros(n))
  pushes, key = comparison.teaching_pushes(cfg.experiment)
  scen = teaching.motion_scenarios(original, zeros(1, T, n), jax.random.split(key, 1),
                                   teaching.silent(pushes, 1))
  one = jax.tree.map(lambda x: jnp.asarray(x)[None], setup.params)
  params = teaching.with_limiter(one, jnp.zeros(1))
  return simulate.canonical_floats(params), simulate.canonical_floats(scen)


def _sds(tree: Any, batch: int, dev: Any) -> Any:
  """``ShapeDtypeStruct`` leaves of ``batch`` rows on ``dev``, placed as
  :func:`mjx_musc.sim.simulate.batch_rollout_chunks` places a chunk on one device
  (``simulate.chunk_sharding``)."""
  import jax

  from mjx_musc.sim import simulate

  sharding = simulate.chunk_sharding([dev])
  return jax.tree.map(lambda x: jax.ShapeDtypeStruct((batch,) + tuple(x.shape[1:]), x.dtype,
                                                     sharding=sharding), tree)


def _analysis(compiled: Any, row: Row) -> None:
  try:
    ma = compiled.memory_analysis()
  except Exception as err:  # noqa: BLE001 - not every backend reports it
    row.status = f"no memory analysis ({type(err).__name__})"
    return
  if ma is None:
    row.status = "no memory analysis"
    return
  row.argument_bytes = int(ma.argument_size_in_bytes)
  row.output_bytes = int(ma.output_size_in_bytes)
  row.temp_bytes = int(ma.temp_size_in_bytes)
  row.alias_bytes = int(ma.alias_size_in_bytes)
  row.total_bytes = row.argument_bytes + row.output_bytes + row.temp_bytes - row.alias_bytes
  row.generated_code_bytes = int(getattr(ma, "generated_code_size_in_bytes", 0) or 0)
  peak = getattr(ma, "peak_memory_in_bytes", None)
  row.xla_peak_bytes = None if peak is None else int(peak)


def compile_whole(setup: Any, p: Any, s: Any, spec: Any, B: int, keep: tuple[str, ...],
                  dev: Any) -> tuple[Any, float, float]:
  """Lower and compile the whole-horizon program for ``B`` rows: ``(compiled, lower_s,
  compile_s)``."""
  from mjx_musc.sim import simulate

  model, data0 = setup.body.mjx_model, simulate.initial_data(setup.body)
  t0 = time.perf_counter()
  lowered = simulate.WholeHorizonProgram(keep).lower(model, data0, _sds(p, B, dev),
                                                     _sds(s, B, dev), spec)
  t1 = time.perf_counter()
  compiled = lowered.compile()
  return compiled, t1 - t0, time.perf_counter() - t1


def compile_segment(setup: Any, p: Any, s: Any, spec: Any, B: int, seg: int,
                    keep: tuple[str, ...], dev: Any) -> tuple[Any, float, float]:
  """Lower and compile the segment program of ``seg`` keyframes for ``B`` rows."""
  import jax
  import jax.numpy as jnp

  from mjx_musc.sim import simulate

  model, data0 = setup.body.mjx_model, simulate.initial_data(setup.body)
  t0 = time.perf_counter()
  ps, ss = _sds(p, B, dev), _sds(s, B, dev)
  state = jax.eval_shape(functools.partial(simulate._rollout_start_jit, spec=spec), model,
                         data0, ps, ss)
  lowered = simulate._rollout_segment_jit.lower(
      model, ps, ss, state, jax.ShapeDtypeStruct((), jnp.int32), spec=spec, n_keyframes=seg,
      keep=keep)
  t1 = time.perf_counter()
  compiled = lowered.compile()
  return compiled, t1 - t0, time.perf_counter() - t1


def measure(cfg: Any, setup: Any, compiled: Any, p: Any, T: int, B: int, dev: Any
            ) -> dict[str, Any]:
  """Run ``compiled`` once on ``B`` real rows and read the device's peak memory."""
  import jax
  import jax.numpy as jnp

  from mjx_musc.model import scenarios
  from mjx_musc.sim import simulate

  t = cfg.experiment.teaching
  real = scenarios.random_push_scenarios(
      jax.random.PRNGKey(0), setup.body, setup.params, 1, T, n_pushes=t.n_pushes,
      max_force=0.0, keyframe_period=cfg.controller.keyframe_period)
  real = simulate.canonical_floats(real)
  stats = lambda: (dev.memory_stats() or {}) if hasattr(dev, "memory_stats") else {}
  before = stats()
  rows = lambda tree: jax.tree.map(lambda x: jnp.broadcast_to(x, (B,) + x.shape[1:]), tree)
  model, data0 = setup.body.mjx_model, simulate.initial_data(setup.body)
  args = jax.device_put((rows(p), rows(real)), dev)
  jax.block_until_ready(args)
  t0 = time.perf_counter()
  out = jax.block_until_ready(compiled(model, data0, *args))
  wall = time.perf_counter() - t0
  after = stats()
  rec: dict[str, Any] = {"T": T, "B": B, "program": "whole", "wall_s": wall,
                         "bytes_in_use_before": before.get("bytes_in_use"),
                         "peak_bytes_before": before.get("peak_bytes_in_use"),
                         "peak_bytes_in_use": after.get("peak_bytes_in_use")}
  if rec["peak_bytes_in_use"] is None or rec["bytes_in_use_before"] is None:
    rec["status"] = f"no memory stats on {dev.platform}"
  elif (rec["peak_bytes_before"] or 0) >= rec["peak_bytes_in_use"]:
    rec["status"] = "peak not raised by this call (an earlier allocation was larger)"
  else:
    rec["status"] = "ok"
    rec["measured_bytes"] = rec["peak_bytes_in_use"] - rec["bytes_in_use_before"]
  del out, args
  return rec


# ------------------------------------------------------------------------------ output


HEADER = (f"{'T':>6} {'B':>6} {'program':<14} {'arg MiB':>9} {'out MiB':>9} {'temp MiB':>9} "
          f"{'total MiB':>10} {'lower s':>8} {'compile s':>9}  status")


def _mib(v: int | None) -> str:
  return "-" if v is None else f"{v / MIB:.4g}"


def _s(v: float | None) -> str:
  return "-" if v is None else f"{v:.1f}"


def _print_row(r: Row) -> None:
  prog = r.program if r.program == "whole" else f"segment {r.keyframes}"
  print(f"{r.T:>6} {r.B:>6} {prog:<14} {_mib(r.argument_bytes):>9} {_mib(r.output_bytes):>9} "
        f"{_mib(r.temp_bytes):>9} {_mib(r.total_bytes):>10} {_s(r.lower_s):>8} "
        f"{_s(r.compile_s):>9}  {r.status}", flush=True)


def main(argv: list[str] | None = None) -> dict[str, Any]:
  """Run the benchmark; print the table; return (and optionally write) the results."""
  args = parse_args(argv)
  from mjx_musc import runtime

  runtime.configure()  # full-precision float32 matmuls, as every mjx-musc run
  import jax

  if args.compile_cache:
    jax.config.update("jax_compilation_cache_dir", args.compile_cache)
  import mujoco

  from mjx_musc.protocol import teaching
  from mjx_musc.sim import simulate

  dev = jax.devices()[0]
  print(f"jax.devices(): {jax.devices()}")
  print(f"device kind: {dev.device_kind} (platform {dev.platform}); CPU: {_cpu_name()}, "
        f"os.cpu_count() = {os.cpu_count()}")
  versions = package_versions(("jax", "jaxlib", "mujoco", "mujoco-mjx", "numpy"))
  print("versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()))
  cfg, setup = load(list(args.override))
  horizons, batches = sorted(set(args.horizons)), sorted(set(args.batches))
  seg = args.time_chunk
  keep = tuple(args.keep or teaching.TEACHING_SIGNALS)
  unknown = [k for k in keep if k not in simulate.Recording.__dataclass_fields__]
  if unknown:
    raise SystemExit(f"--keep: unknown signal(s) {unknown}; valid: "
                     f"{list(simulate.Recording.__dataclass_fields__)}")
  print(f"grid: T {horizons} keyframes × B {batches}; keep {list(keep)}; time chunk {seg} "
        f"keyframes; {setup.body.n_muscles} muscles\n")
  do_measure = args.measure == "on" or (args.measure == "auto" and dev.platform != "cpu")
  measured = None
  rows: list[Row] = []
  print(HEADER)
  for T in horizons:
    spec = simulate.rollout_spec(setup.body, T, cfg.controller)
    p, s = reproduction_row(cfg, setup, T)
    for B in batches:
      for program in args.programs:
        if program == "segment" and T <= seg:
          row = Row(T=T, B=B, program=program, keyframes=seg,
                    status=f"skipped: T ≤ time chunk ({seg}), the whole program runs")
          rows.append(row)
          _print_row(row)
          continue
        row = Row(T=T, B=B, program=program, keyframes=T if program == "whole" else seg,
                  calls=1 if program == "whole" else -(-T // seg))
        rows.append(row)
        try:
          if program == "whole":
            compiled, row.lower_s, row.compile_s = compile_whole(setup, p, s, spec, B, keep,
                                                                 dev)
          else:
            compiled, row.lower_s, row.compile_s = compile_segment(setup, p, s, spec, B, seg,
                                                                   keep, dev)
          _analysis(compiled, row)
          if do_measure and measured is None and program == "whole":
            try:
              measured = measure(cfg, setup, compiled, p, T, B, dev)
            except Exception as err:  # noqa: BLE001 - out of memory is a result
              if not _is_oom(err):
                raise
              measured = {"T": T, "B": B, "status": f"out of memory ({type(err).__name__})"}
            if measured.get("measured_bytes") and row.total_bytes:
              measured["analysis_total_bytes"] = row.total_bytes
              measured["measured_over_analysis"] = measured["measured_bytes"] / row.total_bytes
          del compiled
        except Exception as err:  # noqa: BLE001 - a program too large to compile is a result
          if not _is_oom(err):
            raise
          row.status = f"out of memory while compiling ({type(err).__name__})"
        _print_row(row)

  ok = {(r.T, r.B, r.program): r for r in rows if r.total_bytes}
  t_max = horizons[-1]
  ratios = {}
  for B in batches:
    w, sg = ok.get((t_max, B, "whole")), ok.get((t_max, B, "segment"))
    if w and sg:
      ratios[B] = w.total_bytes / sg.total_bytes
  print()
  for B, r in ratios.items():
    print(f"T = {t_max}, B = {B}: whole / segmented total memory = {r:.3g} "
          f"({_mib(ok[(t_max, B, 'whole')].total_bytes)} / "
          f"{_mib(ok[(t_max, B, 'segment')].total_bytes)} MiB)")
  by_t = {T: [r.compile_s for r in rows if r.T == T and r.program == "whole" and r.compile_s]
          for T in horizons}
  print("whole-program compile s by T: " + ", ".join(
      f"T={T}: {max(v):.1f}" for T, v in by_t.items() if v))
  if measured is not None:
    if measured.get("status") == "ok":
      print(f"measured at T = {measured['T']}, B = {measured['B']}: peak − in use before = "
            f"{measured['measured_bytes'] / MIB:.1f} MiB; analysis total "
            f"{_mib(measured.get('analysis_total_bytes'))} MiB (measured / analysis "
            f"{measured.get('measured_over_analysis', float('nan')):.3g})")
    else:
      print(f"measurement at T = {measured['T']}, B = {measured['B']}: {measured['status']}")
  out = dict(
      meta=dict(devices=[str(d) for d in jax.devices()], device_kind=dev.device_kind,
                platform=dev.platform, cpu=_cpu_name(), cpu_count=os.cpu_count(),
                versions=versions, mujoco_version=mujoco.__version__,
                argv=list(sys.argv[1:] if argv is None else argv), overrides=args.override,
                keep=list(keep), time_chunk=seg, n_muscles=setup.body.n_muscles,
                persistent_cache=bool(jax.config.jax_compilation_cache_dir),
                time=time.strftime("%Y-%m-%dT%H:%M:%S%z")),
      results=[dataclasses.asdict(r) for r in rows],
      ratio_whole_to_segment_at_max_T={str(B): r for B, r in ratios.items()},
      max_T=t_max, measured=measured)
  if args.json:
    write_results(args.json, out)
  return out


if __name__ == "__main__":
  main()
