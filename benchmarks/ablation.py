#!/usr/bin/env python
"""End-to-end throughput of the paper-scale ablation: N teachings × methods × limiter settings.

What is timed is the comparison experiment's protocol
(:func:`mjx_musc.protocol.teaching.teach_and_reproduce`, docs/design.md §5) on the main job's setup
(:func:`mjx_musc.runners.comparison.load_setup` of the composed ``configs/``, so the motion, the
simulated hardware and the pushes are exactly the ``mjx-musc`` defaults unless overridden):
the original motion by CTRL, ``N`` teachings under random pushes with the tension limiter
off and on, the compensation terms, and every method's reproduction of every teaching
without force — ``L · (1 + N · (1 + M))`` rollouts of the default 14 s motion (70
keyframes, 7000 physics steps each) in chunks of ``--batch``.

* **MJX** on the current JAX device(s): :func:`~mjx_musc.protocol.teaching.teach_and_reproduce` is
  called twice in one process with the same inputs. The first call includes every compile
  (the rollout program(s), CTRL, the compensation terms) — reported as *compile + run*;
  the second is the steady state (*after compilation*). Per-stage wall seconds come from
  ``result.seconds``, the total from a timer around the call. The second call's
  :func:`~mjx_musc.sim.simulate.batch_rollout_chunks` calls are recorded (arguments only; the
  library is not changed). After both calls JAX's in-memory caches are cleared and each
  distinct rollout program the protocol ran is compiled ahead of time at its chunk and
  sharding (``jit(...).lower(...).compile()``): the pure rollout compile time;
  ``first − second`` is reported too (it includes CTRL's and the terms' compiles).
  Non-finite teachings (NaN/inf in the teaching's ``θ``, any method's ``θ_rep`` or ``E``)
  are counted, never averaged.
* **C baseline** on all CPU cores of the same machine (``os.cpu_count()`` threads, and any
  ``--cpu-threads``): the same protocol's rollouts through
  :class:`mjx_musc.sim.reference.BatchReference` (C MuJoCo, the control law compiled into
  ``mj_step`` — in NumPy where the host has no C compiler, row key ``law`` — load-cell noise
  from NumPy) for the first ``--c-teachings`` teachings: their rows of the recorded
  teaching batch (:func:`~mjx_musc.protocol.teaching.teaching_batch`, with the originals) and
  reproduction batch (:func:`~mjx_musc.protocol.teaching.reproduction_batch`: the MJX run's
  reproduction commands), converted to NumPy, in batches of at most ``--c-nsim``
  simulations. The rollout cost is linear in the number of rollouts, so C's throughput is
  measured on that subset. Only the C rollouts are timed: the baseline skips CTRL of the
  original and the compensation step, which favours it.

Reported: stage seconds, rollouts, physics steps/s (rollout stages: teaching +
reproduction seconds), teachings × methods × limiter settings per second (end to end),
the goals — ≤ 60 s after compilation for 4096 teachings (× 9 methods × 2 settings), ≥ 1e7
physics steps/s, MJX / C ≥ 20× — and the non-finite teachings. The protocol runs both
stages with one chunk, ``min(--batch, L·(N+1))``: at 4096 teachings and two limiter
settings ``--batch 16384`` gives chunks of 8194 rollouts. ``--compile-cache`` makes the
compile times those of cache loads.

Body model: ``--checkpoint DIR`` loads a trained MAE; ``--random-mae`` a freshly initialised
MAE of the config's network size (timings do not depend on the weights, but its commands
are meaningless: rollouts may be less stable, and a NaN count is then no finding); by
default the exact nominal body (``experiment.body_model=exact``). The cost differs slightly
between them: EST of the exact model is a Gauss–Newton solve, the MAE's one network pass;
CTRL differentiates the network instead of the tendon geometry.

Examples::

  python benchmarks/ablation.py --teachings 4096 --batch 16384 --json ablation_gpu.json  # GPU
  python benchmarks/ablation.py --teachings 4096 --checkpoint runs/mae/<stamp>/checkpoint
  python benchmarks/ablation.py --teachings 2 --c-teachings 1 --duration 0.4 \\
    --methods ALL NONE --batch 8                               # tiny CPU smoke run (~1-2 min)
"""

from __future__ import annotations

import argparse
import contextlib
import inspect
import os
import pathlib
import sys
import time
from collections.abc import Iterator
from typing import Any

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from a checkout without installing
  sys.path.insert(0, str(ROOT))

from benchmarks.common import cpu_name as _cpu_name  # noqa: E402
from benchmarks.common import is_oom as _is_oom  # noqa: E402
from benchmarks.common import package_versions, write_results  # noqa: E402

PAPER_TEACHINGS = 4096
GOAL_SECONDS = 60.0
GOAL_STEPS_PER_S = 1e7
GOAL_RATIO = 20.0
#: The start posture of the default motion: held for the whole of a short ``--duration``.
HOLD = "[0.15,0.85,0.75,0.85,0.3]"
STAGES = ("original", "teaching", "compensation", "reproduction")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
  p = argparse.ArgumentParser(
      description="End-to-end throughput of the comparison protocol (N teachings × methods × "
                  "limiter settings) in MJX, against the same rollouts in C MuJoCo on all "
                  "CPU cores.")
  p.add_argument("--teachings", type=int, default=PAPER_TEACHINGS,
                 help=f"teachings N (default {PAPER_TEACHINGS}, the paper-scale goal's)")
  p.add_argument("--batch", type=int, default=16384,
                 help="rollouts per compiled call (experiment.batch_size; default 16384). The "
                      "protocol caps it at the teaching batch, L·(N+1)")
  p.add_argument("--methods", nargs="+", default=None,
                 help="compensation methods (default: the config's nine)")
  p.add_argument("--limiter", nargs="+", choices=("off", "on"), default=None,
                 help="limiter settings of the teachings (default: the config's, off on)")
  p.add_argument("--duration", type=float, default=None,
                 help="motion length, s (default: the config's 14 s = 70 keyframes); shorter "
                      "than the default motion's waypoints, the motion holds its start "
                      f"posture {HOLD}")
  p.add_argument("--checkpoint", type=str, default=None,
                 help="a trained MAE's checkpoint directory as the body model")
  p.add_argument("--random-mae", action="store_true",
                 help="a freshly initialised MAE of the config's network size as the body "
                      "model (timings only: its rollouts may be unstable)")
  p.add_argument("--override", nargs="*", default=[], metavar="KEY=VALUE",
                 help="further Hydra overrides of the config (e.g. realism=off, or "
                      "experiment.time_chunk=10 for the time-segmented rollouts)")
  p.add_argument("--c-teachings", type=int, default=16,
                 help="teachings of the C baseline (the first ones; default 16)")
  p.add_argument("--c-nsim", type=int, default=4096,
                 help="simulations per mujoco.batch call of the C baseline (a stage's "
                      "rollouts run in batches of at most this; default 4096)")
  p.add_argument("--cpu-threads", type=int, nargs="*", default=[],
                 help="extra C thread counts besides os.cpu_count() (e.g. 2)")
  p.add_argument("--devices", type=int, default=None,
                 help="shard the MJX rollouts over the first this many local devices "
                      "(default: all)")
  p.add_argument("--no-cpu", action="store_true", help="skip the C baseline")
  p.add_argument("--no-compile-probe", action="store_true",
                 help="skip the ahead-of-time compile of the protocol's rollout programs")
  p.add_argument("--compile-cache", type=str, default=None,
                 help="JAX persistent compilation cache directory (default: none, so "
                      "compile times are honest)")
  p.add_argument("--quiet", action="store_true", help="no per-chunk progress lines")
  p.add_argument("--json", type=str, default=None, help="write the results to this file")
  args = p.parse_args(argv)
  for name in ("teachings", "batch", "c_teachings", "c_nsim"):
    if getattr(args, name) < 1:
      p.error(f"--{name.replace('_', '-')} must be >= 1")
  if any(t < 1 for t in args.cpu_threads) or (args.devices is not None and args.devices < 1):
    p.error("--cpu-threads and --devices values must be >= 1")
  if args.duration is not None and args.duration <= 0:
    p.error("--duration must be > 0")
  if args.checkpoint and args.random_mae:
    p.error("--checkpoint and --random-mae exclude each other")
  if args.limiter is not None and len(set(args.limiter)) != len(args.limiter):
    p.error("--limiter settings must be distinct")
  return args








# ------------------------------------------------------------------------------- setup


def config_overrides(args: argparse.Namespace, last_waypoint_time: float | None = None
                     ) -> list[str]:
  """Hydra overrides of the main job's config for this benchmark.

  ``last_waypoint_time``: the time of the config's last waypoint; a ``--duration`` shorter
  than it makes the motion a hold of :data:`HOLD`.
  """
  ov = ["run.jax_cache_dir=null", f"experiment.n_teachings={args.teachings}",
        f"experiment.batch_size={args.batch}"]
  if args.checkpoint:
    ov += ["experiment.body_model=mae", f"experiment.mae.checkpoint={args.checkpoint}"]
  elif args.random_mae:
    ov += ["experiment.body_model=mae"]
  else:
    ov += ["experiment.body_model=exact"]
  if args.methods is not None:
    ov.append("experiment.methods=[" + ",".join(f"'{m}'" for m in args.methods) + "]")
  if args.limiter is not None:
    ov.append("experiment.limiter=[" + ",".join(
        "true" if s == "on" else "false" for s in args.limiter) + "]")
  if args.duration is not None:
    ov.append(f"experiment.motion.duration={args.duration:g}")
    if last_waypoint_time is not None and args.duration < last_waypoint_time:
      ov += [f"experiment.motion.waypoints=[{HOLD}]", "experiment.motion.times=[0.0]"]
  return ov + list(args.override)


def load(args: argparse.Namespace) -> tuple[Any, Any, list[str]]:
  """The validated config and :class:`mjx_musc.runners.comparison.Setup` of this benchmark."""
  from mjx_musc.runners import comparison
  from mjx_musc.runners.registry import load_config

  from mjx_musc.protocol.compensation import check_paper_references

  ov = config_overrides(args)
  cfg = load_config(ov)
  if args.duration is not None:
    ov = config_overrides(args, float(cfg.experiment.motion.times[-1]))
    cfg = load_config(ov)
  # The C baseline's rows rebuild the commands without the measured originals.
  check_paper_references(cfg.experiment.methods, "--methods", "the ablation benchmark",
                         also=("taught",))
  return cfg, comparison.load_setup(cfg), ov


def body_model(args: argparse.Namespace, cfg: Any, setup: Any) -> tuple[Any, str]:
  """The robot's body model (as :func:`mjx_musc.runners.body_models.body_model_for`) and a label."""
  from mjx_musc.model import body_model as body_models, datasets, mae

  c = cfg.experiment.ctrl
  kw = dict(f_min=c.f_min, reg=c.reg, iterations=c.iterations)
  if setup.loaded is not None:
    return (mae.mae_body_model(setup.loaded, setup.body, setup.nominal, **kw),
            f"MAE from {args.checkpoint}")
  if args.random_mae:
    net = cfg.experiment.mae.network
    ds = datasets.analytic_samples(setup.body, setup.nominal, n_samples=256,
                                   seed=cfg.experiment.seed)
    model = mae.init_model(net, mae.fit_normalizer(ds), n_joints=ds.n_joints,
                           n_muscles=ds.n_muscles, joint_names=setup.body.spec.joint_names,
                           muscle_names=setup.body.spec.muscle_names)
    return (mae.mae_body_model(model, setup.body, setup.nominal, **kw),
            f"random MAE {list(net.hidden_sizes)} (untrained)")
  return body_models.exact_body_model(setup.body, setup.nominal, **kw), "exact nominal body"


# -------------------------------------------------------------------------------- MJX


class RolloutRecorder:
  """Records the arguments of every :func:`mjx_musc.sim.simulate.batch_rollout_chunks` call the
  protocol makes (while :meth:`patch` is active), so the benchmark compiles and replays
  exactly the rollout programs and rows the protocol ran, whatever their ``keep``,
  ``time_chunk`` and row layout.

  Attributes:
    calls: one ``{name: value}`` of the bound arguments per call, in call order.
  """

  def __init__(self) -> None:
    self.calls: list[dict[str, Any]] = []

  @contextlib.contextmanager
  def patch(self) -> Iterator[RolloutRecorder]:
    """Route ``simulate.batch_rollout_chunks`` through the recorder (restored on exit)."""
    from mjx_musc.sim import simulate

    original = simulate.batch_rollout_chunks
    sig = inspect.signature(original)

    def recorded(*a: Any, **kw: Any) -> Any:
      bound = sig.bind(*a, **kw)
      bound.apply_defaults()
      self.calls.append(dict(bound.arguments))
      return original(*a, **kw)

    simulate.batch_rollout_chunks = recorded
    try:
      yield self
    finally:
      simulate.batch_rollout_chunks = original


def _nonfinite(result: Any) -> dict[str, Any]:
  """Teachings with NaN/inf in their teaching ``θ``, any ``θ_rep`` or any ``E``."""
  import numpy as np

  E = np.asarray(result.error.E)  # (L, N, M)
  L, N = E.shape[:2]
  fin = lambda x: np.isfinite(np.asarray(x).reshape(L, N, -1)).all(-1)
  bad = ~(fin(E) & fin(result.theta_rep) & fin(result.teaching["theta"]))
  return {"count": int(bad.sum()), "per_limiter": [int(b) for b in bad.sum(1)],
          "of": int(L * N)}


def _call_summary(result: Any, wall: float, n_roll: int, steps: int, n_tml: int
                  ) -> dict[str, Any]:
  sec = {k: float(result.seconds.get(k, float("nan"))) for k in STAGES}
  rollout_s = sec["teaching"] + sec["reproduction"]
  return {"seconds": sec, "total_s": wall, "rollout_s": rollout_s,
          "physics_steps_per_s": steps / max(rollout_s, 1e-12),
          "physics_steps_per_s_end_to_end": steps / max(wall, 1e-12),
          "teachings_methods_limiter_per_s": n_tml / max(wall, 1e-12),
          "nonfinite_teachings": _nonfinite(result), "rollouts": n_roll}


def run_mjx(args: argparse.Namespace, cfg: Any, setup: Any, model: Any, pushes: Any,
            key: Any, methods: Any, limiter: list[bool], devices: Any,
            recorder: RolloutRecorder) -> tuple[dict, Any]:
  """Two calls of :func:`mjx_musc.protocol.teaching.teach_and_reproduce` (the second's rollout
  calls go to ``recorder``); the last result."""
  import numpy as np

  from mjx_musc.protocol import teaching

  exp = cfg.experiment
  L, N, M = len(limiter), exp.n_teachings, len(methods)
  n_roll = L * (1 + N * (1 + M))
  steps = n_roll * setup.spec.physics_steps
  say = (lambda _: None) if args.quiet else print
  out: dict[str, Any] = {"status": "ok"}
  first_E = None
  last = None
  for label in ("first", "second"):
    last = None  # the first call's arrays go before the second call
    print(f"MJX {label} call ({'compile + run' if label == 'first' else 'after compilation'})"
          f": {N} teachings × {L} limiter × {M} methods = {n_roll} rollouts", flush=True)
    kw: dict[str, Any] = {} if devices is None else {"devices": devices}
    if getattr(exp, "time_chunk", None) is not None:  # as the main job passes it
      kw["time_chunk"] = exp.time_chunk
    recorder.calls.clear()
    t0 = time.perf_counter()
    try:
      with recorder.patch() if label == "second" else contextlib.nullcontext():
        res = teaching.teach_and_reproduce(
            setup.body, setup.params, setup.nominal, model, setup.theta_ref, pushes, methods,
            limiter_enabled=limiter, key=key, spec=setup.spec, chunk=exp.batch_size,
            muscle_mask=setup.mask, say=say, **kw)
    except Exception as err:  # noqa: BLE001 - out of memory is a result, the rest raises
      if not _is_oom(err):
        raise
      out["status"] = (f"out of memory in the {label} call ({type(err).__name__}); try a "
                       f"smaller --batch than {exp.batch_size}")
      print(out["status"])
      break
    wall = time.perf_counter() - t0
    out[label] = _call_summary(res, wall, n_roll, steps, N * M * L)
    E = np.asarray(res.error.E, np.float64)
    if first_E is not None:  # the same inputs: the same numbers (a determinism check)
      diff = np.abs(first_E - E)
      out["max_abs_E_difference_first_second_deg"] = (
          float(np.nanmax(diff)) if np.isfinite(diff).any() else None)
    first_E = E
    last = res
  if "first" in out and "second" in out:
    out["compile_s_first_minus_second"] = max(out["first"]["total_s"] - out["second"]["total_s"],
                                              0.0)
  return out, last


def _rows_sds(tree: Any, rows: int, sharding: Any) -> Any:
  """``ShapeDtypeStruct`` leaves of ``rows`` rows, as ``batch_rollout_chunks`` passes them
  (floats as float32, :func:`mjx_musc.sim.simulate.canonical_floats`), without copying."""
  import jax
  import numpy as np

  def one(x: Any) -> Any:
    dt = np.dtype(x.dtype)
    dt = (np.dtype(np.float32) if np.issubdtype(dt, np.floating)
          else jax.dtypes.canonicalize_dtype(dt))
    return jax.ShapeDtypeStruct((rows,) + tuple(np.shape(x)[1:]), dt, sharding=sharding)
  return jax.tree.map(one, tree)


def compile_probe(calls: list[dict[str, Any]]) -> dict[str, Any]:
  """Ahead-of-time compile (lower + compile) of each distinct rollout program the protocol
  ran (``calls`` of :class:`RolloutRecorder`), after clearing JAX's in-memory caches.

  The programs are lowered for one chunk with the placement and the program
  ``batch_rollout_chunks`` gives them (``simulate.chunk_sharding``,
  ``simulate.WholeHorizonProgram``), so they are the very programs of the run.
  """
  import jax
  import jax.numpy as jnp

  from mjx_musc.sim import simulate

  jax.clear_caches()
  out: dict[str, Any] = {"persistent_cache": bool(jax.config.jax_compilation_cache_dir),
                         "programs": []}
  seen: dict[Any, int] = {}
  for i, c in enumerate(calls):
    spec, keep = c["spec"], tuple(c["keep"])
    devices = list(c.get("devices") or jax.local_devices())
    chunk = -(-int(c["chunk"]) // len(devices)) * len(devices)
    T = spec.n_keyframes
    seg = T if c.get("time_chunk") is None else int(c["time_chunk"])
    key = (spec, keep, chunk, min(seg, T), tuple(str(d) for d in devices))
    if key in seen:  # the same program: compiled once in the run
      out["programs"].append({"call": i, "same_program_as_call": seen[key],
                              "keep": list(keep), "chunk": chunk})
      continue
    seen[key] = i
    model, data0 = c["body"].mjx_model, simulate.initial_data(c["body"])
    rows = simulate.chunk_sharding(devices)
    if len(devices) > 1:
      model, data0 = jax.device_put((model, data0), simulate.replicated_sharding(devices))
    p, s = _rows_sds(c["params"], chunk, rows), _rows_sds(c["scenarios"], chunk, rows)
    rec: dict[str, Any] = {"call": i, "keep": list(keep), "chunk": chunk,
                           "devices": len(devices), "keyframes_per_call": min(seg, T)}
    t0 = time.perf_counter()
    if seg >= T:
      lowered = [simulate.WholeHorizonProgram(keep).lower(model, data0, p, s, spec)]
    else:  # the time-chunked path: the start program and the segment programs it runs
      state = jax.eval_shape(lambda m, d, pp, ss: simulate._rollout_start_jit(
          m, d, pp, ss, spec=spec), model, data0, p, s)
      state = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=rows),
                           state)  # on the device(s), as the start program leaves it
      k0 = jax.ShapeDtypeStruct((), jnp.int32)
      lowered = [simulate._rollout_start_jit.lower(model, data0, p, s, spec=spec)]
      for n in sorted({min(seg, T - k) for k in range(0, T, seg)}):
        lowered.append(simulate._rollout_segment_jit.lower(
            model, p, s, state, k0, spec=spec, n_keyframes=n, keep=keep))
    t1 = time.perf_counter()
    compiled = [lo.compile() for lo in lowered]
    t2 = time.perf_counter()
    rec.update(lower_s=t1 - t0, compile_s=t2 - t1)
    try:
      need = 0
      for comp in compiled:
        ma = comp.memory_analysis()
        need = max(need, int(ma.argument_size_in_bytes + ma.output_size_in_bytes
                             + ma.temp_size_in_bytes - ma.alias_size_in_bytes))
      rec["device_bytes"] = need
    except Exception:  # noqa: BLE001 - not every backend reports it
      rec["device_bytes"] = None
    out["programs"].append(rec)
  out["total_s"] = sum(r.get("lower_s", 0.0) + r.get("compile_s", 0.0) for r in out["programs"])
  return out


# ---------------------------------------------------------------------------- C MuJoCo


def c_rows_from_calls(calls: list[dict[str, Any]], n_teach: int, n_meth: int, n_lim: int,
                      n_c: int) -> tuple[Any, Any, Any, Any] | None:
  """The first ``n_c`` teachings' rows of the recorded teaching and reproduction calls
  (NumPy): ``(teach_params, teach_scen, rep_params, rep_scen)``, or ``None`` where the calls
  do not have the documented row layout (:func:`mjx_musc.protocol.teaching.teaching_batch`:
  ``(limiter, teaching)`` then one original per limiter setting;
  :func:`mjx_musc.protocol.teaching.reproduction_batch`: ``(limiter, teaching, method)``)."""
  import jax
  import numpy as np

  if len(calls) != 2:
    return None
  n_rows = [int(np.shape(c["scenarios"].l0)[0]) for c in calls]
  if n_rows != [n_lim * (n_teach + 1), n_lim * n_teach * n_meth]:
    return None
  lim, t, m = np.arange(n_lim), np.arange(n_c), np.arange(n_meth)
  teach_idx = np.concatenate([(lim[:, None] * n_teach + t[None]).ravel(),
                              n_lim * n_teach + lim])
  rep_idx = ((lim[:, None, None] * n_teach + t[None, :, None]) * n_meth + m[None, None]).ravel()
  pick = lambda tree, idx: jax.tree.map(lambda x: np.asarray(x[idx]), tree)
  return (pick(calls[0]["params"], teach_idx), pick(calls[0]["scenarios"], teach_idx),
          pick(calls[1]["params"], rep_idx), pick(calls[1]["scenarios"], rep_idx))


def c_batches(cfg: Any, setup: Any, model: Any, result: Any, pushes: Any, key: Any,
              methods: Any, limiter: list[bool], n_c: int) -> tuple[Any, Any, Any, Any]:
  """Teaching and reproduction rows of the first ``n_c`` teachings rebuilt from the
  result (JAX arrays): ``(teach_params, teach_scen, rep_params, rep_scen)`` — the fallback
  of :func:`c_rows_from_calls`.

  The reproduction commands are recomputed from the MJX run's teaching data with
  :func:`mjx_musc.protocol.teaching.reproduction_commands` (``TeachingResult`` does not keep them);
  the keys are split as :func:`mjx_musc.protocol.teaching.sweep_teach_and_reproduce` splits them.
  """
  import jax
  import jax.numpy as jnp
  import numpy as np

  from mjx_musc.protocol import teaching

  L = len(limiter)
  lim = np.asarray(limiter, np.float32)
  one = lambda tree: jax.tree.map(lambda x: jnp.asarray(x)[None], tree)
  sub = jax.tree.map(lambda x: x[:n_c], pushes)
  k_orig, k_teach, k_rep = jax.random.split(key, 3)
  original = result.original.replace(l0=jnp.asarray(result.original.l0)[None])  # (P=1, n)
  points = one(setup.params)
  tp, ts = teaching.teaching_batch(original, points, sub, lim, k_teach, k_orig)
  rows = lambda x: jnp.asarray(np.asarray(x)[:, :n_c].reshape((L * n_c,) + x.shape[2:]))
  rep = teaching.reproduction_commands(
      methods, model, teaching.point_rows(one(setup.nominal), L * n_c), original,
      rows(result.teaching["l"]), rows(result.teaching["f"]),
      rows(result.teaching["delta_l_e"]), muscle_mask=setup.mask)
  commands = np.asarray(jax.device_get(rep.commands))
  rp, rs = teaching.reproduction_batch(original, points, commands, sub, L, k_rep)
  return tp, ts, rp, rs


def run_c(args: argparse.Namespace, setup: Any, batches: tuple[Any, Any, Any, Any],
          n_c: int, n_meth: int, n_lim: int) -> list[dict[str, Any]]:
  """Time the C rollouts of both stages for every thread count."""
  import jax
  import numpy as np

  from mjx_musc.sim import reference, rollouts

  tp, ts, rp, rs = (jax.tree.map(np.asarray, b) for b in batches)
  spec = setup.spec
  threads = []
  for t in [os.cpu_count() or 1] + list(args.cpu_threads):
    if t not in threads:
      threads.append(t)
  results = []
  for nthread in threads:
    refs: dict[int, Any] = {}
    rec: dict[str, Any] = {"threads": nthread, "teachings": n_c, "device": f"cpu:{_cpu_name()}",
                           "law": rollouts.c_law()[0],  # compiled, or NumPy without cc
                           "nonfinite_rollouts": 0}
    for stage, p, s in (("teaching", tp, ts), ("reproduction", rp, rs)):
      n_rows = int(s.l0.shape[0])
      wall = 0.0
      for a in range(0, n_rows, args.c_nsim):
        b = min(a + args.c_nsim, n_rows)
        if b - a not in refs:
          refs[b - a] = reference.BatchReference(setup.body, b - a, nthread=nthread,
                                                 noise="numpy", seed=0)
        cut = lambda tree: jax.tree.map(lambda x: x[a:b], tree)
        pc, sc = cut(p), cut(s)
        t0 = time.perf_counter()
        out = refs[b - a].rollout(pc, sc, spec)
        wall += time.perf_counter() - t0
        th = np.asarray(out.theta)
        rec["nonfinite_rollouts"] += int((~np.isfinite(th.reshape(th.shape[0], -1)).all(-1)).sum())
      rec[f"{stage}_s"] = wall
      rec[f"{stage}_rollouts"] = n_rows
    refs.clear()
    rec["rollouts"] = rec["teaching_rollouts"] + rec["reproduction_rollouts"]
    rec["wall_s"] = rec["teaching_s"] + rec["reproduction_s"]
    rec["physics_steps_per_s"] = rec["rollouts"] * spec.physics_steps / rec["wall_s"]
    rec["teachings_methods_limiter_per_s"] = n_c * n_meth * n_lim / rec["wall_s"]
    results.append(rec)
    _print_row(f"C, {nthread} threads", rec["device"], n_c, rec["rollouts"], rec["wall_s"],
               rec["physics_steps_per_s"], rec["teachings_methods_limiter_per_s"])
  return results


# ------------------------------------------------------------------------------ output


HEADER = (f"{'impl':<28} {'device':<30} {'teach.':>6} {'rollouts':>8} {'wall s':>9} "
          f"{'steps/s':>9} {'t×m×l/s':>9}")


def _fmt(v: float | None, spec: str) -> str:
  return "-" if v is None else format(v, spec)


def _print_row(impl: str, device: str, teachings: int, rollouts: int, wall: float | None,
               steps: float | None, tml: float | None) -> None:
  print(f"{impl:<28} {device[:30]:<30} {teachings:>6} {rollouts:>8} {_fmt(wall, '.3f'):>9} "
        f"{_fmt(steps, '.3g'):>9} {_fmt(tml, '.3g'):>9}", flush=True)


def _stage_table(mjx: dict[str, Any]) -> None:
  print(f"\n{'stage':<14} {'compile + run s':>16} {'after compile s':>16}")
  for k in STAGES + ("total",):
    cells = []
    for call in ("first", "second"):
      r = mjx.get(call)
      cells.append(None if r is None else r["total_s"] if k == "total" else r["seconds"][k])
    print(f"{k:<14} {_fmt(cells[0], '.3f'):>16} {_fmt(cells[1], '.3f'):>16}")


def _goal(ok: bool | None) -> str:
  return "n/a" if ok is None else ("met" if ok else "NOT met")


def main(argv: list[str] | None = None) -> dict[str, Any]:
  """Run the benchmark; print the table and a summary; return (and optionally write) it."""
  args = parse_args(argv)
  from mjx_musc import runtime

  runtime.configure()  # full-precision float32 matmuls, as every mjx-musc run
  import jax

  if args.compile_cache:
    jax.config.update("jax_compilation_cache_dir", args.compile_cache)
  import mujoco

  from mjx_musc.protocol import compensation
  from mjx_musc.runners import comparison

  all_dev = jax.local_devices()
  devices = None if args.devices is None else all_dev[:args.devices]
  n_dev = len(all_dev if devices is None else devices)
  print(f"jax.devices(): {jax.devices()}  (rollouts sharded over {n_dev})")
  print(f"device kind: {all_dev[0].device_kind} (platform {all_dev[0].platform}); "
        f"CPU: {_cpu_name()}, os.cpu_count() = {os.cpu_count()}")
  versions = package_versions(("jax", "jaxlib", "mujoco", "mujoco-mjx", "numpy"))
  print("versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()))

  cfg, setup, overrides = load(args)
  exp = cfg.experiment
  model, model_note = body_model(args, cfg, setup)
  methods = compensation.get_methods(exp.methods)
  limiter = [bool(x) for x in exp.limiter]
  L, N, M = len(limiter), exp.n_teachings, len(methods)
  pushes, key = comparison.teaching_pushes(exp)
  chunk = int(max(1, min(exp.batch_size, L * (N + 1))))  # as teach_and_reproduce
  chunk = -(-chunk // n_dev) * n_dev  # as batch_rollout_chunks
  print(f"setup: {setup.note}; body model: {model_note}; methods {[m.name for m in methods]}; "
        f"limiter {['on' if x else 'off' for x in limiter]}; --batch {exp.batch_size} → "
        f"chunk {chunk} rollouts per call")
  if args.random_mae:
    print("WARNING: --random-mae: an untrained network's commands; its rollouts may be "
          "unstable (timings only)")
  print()

  recorder = RolloutRecorder()
  mjx, result = run_mjx(args, cfg, setup, model, pushes, key, methods, limiter, devices,
                        recorder)
  c_rows: list[dict[str, Any]] = []
  probe = None
  n_c = min(args.c_teachings, N)
  c_source = None
  recorded: list[dict[str, Any]] = []
  if result is not None:
    batches = None
    if not args.no_cpu:
      batches = c_rows_from_calls(recorder.calls, N, M, L, n_c)
      c_source = "recorded MJX rollout rows"
      if batches is None:
        batches = c_batches(cfg, setup, model, result, pushes, key, methods, limiter, n_c)
        c_source = "rebuilt (teaching_batch, reproduction_commands, reproduction_batch)"
    print("\n" + HEADER)
    dev_name = f"{all_dev[0].platform}:{all_dev[0].device_kind}"
    for label, call in (("MJX after compilation", "second"), ("MJX compile + run", "first")):
      r = mjx.get(call)
      if r is None:
        continue
      _print_row(label, dev_name, N, r["rollouts"], r["total_s"], r["physics_steps_per_s"],
                 r["teachings_methods_limiter_per_s"])
    if not args.no_cpu:
      c_rows = run_c(args, setup, batches, n_c, M, L)
    recorded = [{k: c[k] for k in ("keep", "chunk", "time_chunk") if k in c}
                for c in recorder.calls]
    if not args.no_compile_probe and recorder.calls:
      print("\ncompiling the protocol's rollout programs ahead of time (in-memory caches "
            "cleared)…", flush=True)
      probe = compile_probe(recorder.calls)
    recorder.calls.clear()
    _stage_table(mjx)
    if probe:
      parts = [f"call {r['call']} (keep {len(r['keep'])} signals, chunk {r['chunk']}"
               + (f", segments of {r['keyframes_per_call']} keyframes"
                  if r.get("keyframes_per_call", setup.spec.n_keyframes)
                  < setup.spec.n_keyframes else "") + "): "
               + (f"{r['lower_s']:.1f} s lower + {r['compile_s']:.1f} s compile"
                  if "lower_s" in r else f"the program of call {r['same_program_as_call']}")
               for r in probe["programs"]]
      print("rollout programs compiled ahead of time: " + "; ".join(parts)
            + (" (persistent compilation cache on: not honest compile times)"
               if probe["persistent_cache"] else ""))
    if "compile_s_first_minus_second" in mjx:
      print(f"first − second call: {mjx['compile_s_first_minus_second']:.1f} s (all compiles: "
            f"rollouts, CTRL, compensation terms)")

  second = mjx.get("second")
  best_c = max(c_rows, key=lambda r: r["teachings_methods_limiter_per_s"]) if c_rows else None
  c_all = next((r for r in c_rows if r["threads"] == (os.cpu_count() or 1)), None)
  ratio = ratio_steps = None
  if second and c_all:
    ratio = second["teachings_methods_limiter_per_s"] / c_all["teachings_methods_limiter_per_s"]
    ratio_steps = second["physics_steps_per_s"] / c_all["physics_steps_per_s"]
  paper_scale = N >= PAPER_TEACHINGS and M >= 9 and L >= 2 and setup.spec.n_keyframes >= 70
  goals = {
      "paper_scale": paper_scale,
      "seconds_after_compile": second["total_s"] if second else None,
      "seconds_linear_projection_to_4096": (second["total_s"] * PAPER_TEACHINGS / N
                                            if second else None),
      "seconds_goal_met": (second["total_s"] <= GOAL_SECONDS) if second and paper_scale
      else None,
      "physics_steps_per_s": second["physics_steps_per_s"] if second else None,
      "steps_goal_met": (second["physics_steps_per_s"] >= GOAL_STEPS_PER_S) if second
      else None,
      "ratio_mjx_to_c": ratio,
      "ratio_goal_met": (ratio >= GOAL_RATIO) if ratio is not None else None,
  }
  nonfinite = second["nonfinite_teachings"] if second else None
  print()
  if second:
    summary = (f"ablation: {N} teachings × {M} methods × {L} limiter settings "
               f"({setup.spec.n_keyframes} keyframes) in {second['total_s']:.2f} s after "
               f"compilation (goal ≤ {GOAL_SECONDS:g} s at {PAPER_TEACHINGS}: "
               f"{_goal(goals['seconds_goal_met'])}"
               + ("" if paper_scale else
                  f"; linear projection {goals['seconds_linear_projection_to_4096']:.3g} s")
               + f"); {second['physics_steps_per_s']:.3g} physics steps/s (goal ≥ 1e7: "
               f"{_goal(goals['steps_goal_met'])}); MJX / C"
               + (f" ({c_all['threads']} threads) = {ratio:.3g}× (goal ≥ {GOAL_RATIO:g}×: "
                  f"{_goal(goals['ratio_goal_met'])})" if ratio is not None else ": not run")
               + f"; {nonfinite['count']} of {nonfinite['of']} teachings non-finite")
  else:
    summary = f"ablation: MJX did not finish ({mjx['status']})"
  print(summary)
  out = dict(
      meta=dict(devices=[str(d) for d in jax.devices()], device_kind=all_dev[0].device_kind,
                platform=all_dev[0].platform, n_devices_used=n_dev, cpu=_cpu_name(),
                cpu_count=os.cpu_count(), versions=versions, mujoco_version=mujoco.__version__,
                argv=list(sys.argv[1:] if argv is None else argv), overrides=overrides,
                persistent_cache=bool(jax.config.jax_compilation_cache_dir),
                time=time.strftime("%Y-%m-%dT%H:%M:%S%z")),
      config=dict(teachings=N, methods=[m.name for m in methods], limiter=limiter,
                  n_keyframes=setup.spec.n_keyframes, duration_s=setup.spec.duration,
                  physics_steps_per_rollout=setup.spec.physics_steps, batch=exp.batch_size,
                  chunk=chunk, time_chunk=getattr(exp, "time_chunk", None),
                  body_model=model_note, seed=exp.seed,
                  rollouts=L * (1 + N * (1 + M))),
      mjx=mjx, rollout_calls=recorded, compile_probe=probe,
      c_teachings=n_c, c_rows_source=c_source, c=c_rows,
      best_c=best_c, ratio_mjx_to_c=ratio, ratio_steps_mjx_to_c=ratio_steps, goals=goals,
      nonfinite_teachings=nonfinite, summary=summary)
  if args.json:
    write_results(args.json, out)
  return out


if __name__ == "__main__":
  main()
