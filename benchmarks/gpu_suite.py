#!/usr/bin/env python
"""One-command GPU benchmark suite: the main job, the ablation benchmark, rollout throughput.

Three stages, each a subprocess with a time budget (a stage that runs out is stopped and
reported, never waited for), then validity checks; everything lands in one compact
directory. On one H100 or H200 the whole suite is meant to end within 9 minutes,
compiles included (``--deadline``, default 530 s of stages; the budgets: ``BUDGETS``).
A stage is done when its output is written — the main job's ``COMPLETE`` marker, the
benchmarks' ``--json`` — even if its process is slow to exit: the outputs are copied at
once and a process still running ``DONE_GRACE_S`` later is stopped (status ``ok``, with a
``note``). A stage process exits right after recording its memory (``os._exit``: no
interpreter teardown, which took > 7.5 s after the main job's last line on an H200).

1. **main** — the main job, ``python -m mjx_musc.cli experiment.n_teachings=4096
   experiment.batch_size=16384 backend=mjx run.dir=…``: MAE data, the MAE trained in the
   run, the comparison protocol, E table. Its compact files (``metrics.json``,
   ``E_table.{csv,md}``, ``E_bars.png``, the config) are copied into ``<out>/main/``;
   the large arrays and the checkpoint stay in the work directory (``--keep-work``).
2. **ablation** — ``benchmarks/ablation.py --teachings 4096 --batch 16384 --checkpoint
   <main's checkpoint>``: the protocol twice in one process (the second call is the steady
   state; goal ≤ 60 s for its 5.7e8 physics steps) and the C MuJoCo baseline on all host
   cores for the first ``--c-teachings`` teachings' rows (``<out>/stages/ablation.json``).
3. **rollout** — ``benchmarks/rollout.py --batches 4096 16384 65536``: physics steps/s of
   the batched rollout in MJX against C MuJoCo on all host cores, same run (goals ≥ 1e7
   steps/s and ≥ 20× C; ``<out>/stages/rollout.json``).

Every stage process records its JAX devices' ``memory_stats()['peak_bytes_in_use']`` when
it exits (``<out>/stages/<stage>_memory.json``; null where the backend has no memory stats,
e.g. on a CPU). The stages share one persistent JAX compilation cache (``--compile-cache``;
by default a fresh, empty directory, so the main job's compile times are a first run's;
the ablation's first call then loads some of the main job's programs — its steady state,
the number that matters, is unaffected).

Validity checks (printed; a failed one makes the exit status 1):

* ``finite``: no non-finite teaching — the main job's ``excluded_teachings``, both MJX
  calls of the ablation and its C rows, the rollout stage's MJX scenarios;
* ``original_motion``: the original motion's mean ``|θ_orig − θ_ref|`` (the physics
  check's ``posture_error_mean_deg``) within 0.3° of the CPU reference run's;
* ``est``: the MAE trained in the run has a test EST ≤ 0.35°;
* ``e_orderings``: per limiter setting, every pair of methods the CPU reference ranks
  apart (E_table.csv's ``rank``) is not ranked the other way round (ties are reported,
  not failed).

The CPU reference is ``docs/runs/comparison_cpu`` (``--cpu-reference``). With ``--small``
every stage shrinks (the notebooks' small comparison preset with a tiny MAE, a 0.4 s
ablation of 2 teachings, rollouts of 1 keyframe at batch 4) so the suite runs on a CPU;
the three checks against the CPU run then cannot hold (other shapes, a 4-epoch MAE) and
are reported as ``not applicable (small)`` — the finiteness check still runs.
``--reference-checks on`` applies them anyway (the tests do, against doctored references).

Outputs in ``--out``: ``summary.json``, ``tables.md``, ``rollout_steps_per_s.png``,
``logs/<stage>.log``, ``stages/*.json``, ``main/``. ``--archive PATH`` packs the directory
(and the record) into one ``.tar.gz``, for a machine that returns only a few files.
``--record`` (not with ``--small``)
also writes ``docs/benchmarks/gpu_suite.json``: best rollout steps/s, the ratio to C on
all cores, the ablation's steady-state seconds, the card and the date. ``--recheck DIR``
re-reads a suite directory and redoes the checks, tables and figure without running
anything.

Exit status: 0 all stages ran and every applicable check passed; 1 a validity check
failed; 2 bad arguments; 3 a stage failed or ran out of its budget (no check failed).

Examples::

  python benchmarks/gpu_suite.py --out gpu_suite_out --record          # on one H100/H200
  python benchmarks/gpu_suite.py --small --out /tmp/gpu_suite_small     # CPU smoke run
  python benchmarks/gpu_suite.py --recheck gpu_suite_out --cpu-reference docs/runs/comparison_cpu
"""

from __future__ import annotations

import argparse
import csv
import importlib.util
import json
import logging
import math
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from typing import Any

ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run from a checkout without installing
  sys.path.insert(0, str(ROOT))

from benchmarks.common import cpu_name, package_versions  # noqa: E402

STAGES = ("main", "ablation", "rollout")
GOAL_ABLATION_S = 60.0
GOAL_STEPS_PER_S = 1e7
GOAL_RATIO = 20.0
ORIGINAL_TOL_DEG = 0.3
MAX_EST_DEG = 0.35
CPU_REFERENCE = ROOT / "docs" / "runs" / "comparison_cpu"
RECORD_PATH = ROOT / "docs" / "benchmarks" / "gpu_suite.json"
#: Files of the main job's run directory copied into ``<out>/main/`` (all small).
MAIN_FILES = ("metrics.json", "E_table.csv", "E_table.md", "E_bars.png", "config.yaml",
              "overrides.yaml", "versions.json", "loss_curves.csv", "COMPLETE", "FAILED")
#: ``deadline`` (s, all stages) and each stage's nominal budget (s). ``--small``'s are a
#: safety net only: on a loaded 2-core CPU its stages take minutes (mostly tracing and
#: compiling), and a stage stopped there would test nothing. Full: from one H200 run at
#: 4 096 teachings (the main job stopped at its 265 s, the rollouts at 65 s) and the
#: changes since, each budget >= 25 % over the stage's expected wall time, and the deadline
#: such that the suite ends within ~540 s (a stage stopped at the deadline takes <= 10 s
#: more to stop, the summary ~3 s). Expected (estimates, not measured on a card):
#:
#: * main ~272 s: the job's own 257.5 s (its ``total_s``), -1 s the E table's bootstrap
#:   (vectorised), +4 s the tendon-path check of 4 096 x 2 teachings' 70 keyframes and
#:   +1.5 s the larger ``teaching.npz`` (commit 417d7b4; both measured on the 2-core CPU),
#:   ~10 s process start; its exit no longer counts (``os._exit``, ``COMPLETE``);
#: * ablation ~140 s: steady state 42.1 s, the first call ~60 s (the same work plus
#:   tracing; its programs load from the main job's cache), the C rows ~10 s (2.25e6 steps
#:   at 2.4e5 steps/s), start and set-up ~25 s — from its parts: the stage's own wall time
#:   was not recorded;
#: * rollout ~90 s: start ~8 s, the scenarios' shapes ~8 s, then the three programs'
#:   lowering and compiles (~24.5 s each one after the other before) concurrent with the
#:   65 536-scenario build (28.8 s before) ~45 s, the MJX timings ~8 s, C ~15 s.
#:
#: The estimates sum to ~500 s: the budgets cannot all be used in full within the deadline;
#: a stage that ends early leaves its time to the later ones (:func:`run_stages`).
BUDGETS = {"full": {"deadline": 530.0, "main": 340.0, "ablation": 175.0, "rollout": 115.0},
           "small": {"deadline": 1500.0, "main": 700.0, "ablation": 500.0, "rollout": 300.0}}
#: Seconds a stage process may go on after its output is complete before it is stopped
#: (``--small``: more, a loaded 2-core CPU is slow at everything; stopping costs its
#: exit status, not its outputs).
DONE_GRACE_S = {"full": 10.0, "small": 60.0}
#: Seconds between checks of a running stage (its exit, its done marker, its budget).
POLL_S = 0.5
#: The stages' arguments besides the paths (the main job's Hydra overrides; the scripts'
#: flags). ``--small``'s main job is the notebooks' small comparison preset (below).
FULL_MAIN = ["experiment.n_teachings=4096", "experiment.batch_size=16384"]
FULL_ABLATION = ["--teachings", "4096", "--batch", "16384", "--c-teachings", "16"]
FULL_ROLLOUT = ["--batches", "4096", "16384", "65536", "--cpu-batches", "256", "1024", "4096",
                "--repeats", "2", "--max-seconds", "5"]
SMALL_ABLATION = ["--teachings", "2", "--duration", "0.4", "--methods", "ALL", "NONE",
                  "--batch", "8", "--c-teachings", "1"]
SMALL_ROLLOUT = ["--batches", "4", "--keyframes", "1", "--cpu-batches", "2", "4",
                 "--repeats", "1"]
NA_SMALL = "not applicable (small)"


def small_main_overrides() -> list[str]:
  """The small comparison of ``notebooks/make_small_results.py`` (the tests' shapes: 4
  teachings of a 4 s motion, a 4-epoch MAE of 32 × 32; the physics check warns)."""
  path = ROOT / "notebooks" / "make_small_results.py"
  spec = importlib.util.spec_from_file_location("make_small_results", path)
  module = importlib.util.module_from_spec(spec)
  spec.loader.exec_module(module)
  # The suite measures compute: no video (the notebooks' preset renders a tiny one).
  return [a for a in module.COMPARISON if not a.startswith("experiment.video.")]


# --------------------------------------------------------------------- stage processes


def _device_memory() -> dict[str, Any]:
  """Peak device memory of this process's JAX devices (``None`` where not reported)."""
  if "jax" not in sys.modules:
    return {"peak_bytes_in_use": None, "note": "JAX was never imported"}
  try:
    import jax

    devices = []
    for d in jax.local_devices():
      try:
        stats = d.memory_stats() or {}
      except Exception:  # noqa: BLE001 - backends without memory stats
        stats = {}
      devices.append({"device": str(d), "device_kind": d.device_kind, "platform": d.platform,
                      "peak_bytes_in_use": stats.get("peak_bytes_in_use"),
                      "bytes_limit": stats.get("bytes_limit")})
  except Exception as err:  # noqa: BLE001 - never lose the stage's own exit status
    return {"peak_bytes_in_use": None, "note": f"{type(err).__name__}: {err}"}
  peaks = [d["peak_bytes_in_use"] for d in devices if d["peak_bytes_in_use"] is not None]
  return {"peak_bytes_in_use": max(peaks) if peaks else None, "devices": devices}


def run_wrapped(memory_json: str, target: list[str]) -> int:
  """Run ``target`` (``-m module args…`` or ``script args…``) in this process, then write
  its devices' peak memory to ``memory_json`` (also when it is stopped by SIGTERM) and exit
  at once (``os._exit``, after flushing): the stage's outputs are written by then, and the
  interpreter's teardown (JAX's backends, threads) is no part of the stage (after the main
  job's last line on an H200 it took > 7.5 s, past the stage's budget)."""
  import runpy

  def record(status: Any) -> None:
    out = _device_memory()
    out["exit"] = status
    pathlib.Path(memory_json).write_text(json.dumps(out, indent=2))

  def on_term(signum: int, frame: Any) -> None:
    try:
      record("terminated")
    finally:
      sys.stdout.flush()
      sys.stderr.flush()
      os._exit(128 + signum)

  signal.signal(signal.SIGTERM, on_term)
  code: Any = 0
  try:
    if target[0] == "-m":
      sys.argv = [target[1], *target[2:]]
      runpy.run_module(target[1], run_name="__main__", alter_sys=True)
    else:
      sys.argv = list(target)
      runpy.run_path(target[0], run_name="__main__")
  except SystemExit as e:
    code = e.code
  except BaseException:
    code = 1
    record(code)
    raise
  record(code)
  status = code if isinstance(code, int) else (0 if code is None else 1)
  if isinstance(code, str):  # sys.exit("message") prints it, as Python's own exit does
    print(code, file=sys.stderr)
  logging.shutdown()
  sys.stdout.flush()
  sys.stderr.flush()
  os._exit(status)


def _kill(proc: subprocess.Popen) -> None:
  """SIGTERM the stage's process group, SIGKILL it after 5 s (the SIGTERM handler of
  :func:`run_wrapped` only writes the memory record; a process that does not answer in
  5 s is inside native code that would not answer in 20 either)."""
  for sig, wait in ((signal.SIGTERM, 5), (signal.SIGKILL, 5)):
    try:
      os.killpg(proc.pid, sig)
    except ProcessLookupError:
      return
    try:
      proc.wait(timeout=wait)
      return
    except subprocess.TimeoutExpired:
      continue


def _last_error(log: pathlib.Path) -> str | None:
  """The stage's last error line (``mjx-musc: …`` or a Python exception)."""
  try:
    lines = [ln.strip() for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
  except OSError:
    return None
  for ln in reversed(lines):
    if ln.startswith("mjx-musc:") or "Error" in ln.split(":")[0]:
      return ln[:300]
  return lines[-1][:300] if lines else None


def run_stage(name: str, target: list[str], budget: float, out: pathlib.Path,
              env: dict[str, str], *, done_marker: pathlib.Path | None = None,
              on_done: Callable[[], None] | None = None,
              grace: float = DONE_GRACE_S["full"]) -> dict[str, Any]:
  """Run one stage (wrapped, see :func:`run_wrapped`) with a time budget.

  Args:
    done_marker: a file the stage writes when its work is complete (the main job's
      ``COMPLETE``, a benchmark's ``--json``): from then on the stage counts as done —
      ``on_done`` runs at once (copying its outputs), and a process still running
      ``grace`` s later, or at the budget, is stopped with status ``ok`` (``note`` says so).
    on_done: called once, when ``done_marker`` appears.
  """
  log = out / "logs" / f"{name}.log"
  memory_json = out / "stages" / f"{name}_memory.json"
  cmd = [sys.executable, str(pathlib.Path(__file__).resolve()), "--_wrap", str(memory_json),
         "--", *target]
  shown = " ".join(["python", *target])
  rec: dict[str, Any] = {"command": shown, "budget_s": round(budget, 1),
                         "log": str(log.relative_to(out))}
  if budget < 5:
    rec.update(status="skipped (no time left before the deadline)", wall_s=0.0)
    return rec
  print(f"[{name}] {shown}\n[{name}] budget {budget:.0f} s, log {log}", flush=True)
  # A marker left by an earlier run (a reused --work-dir or --out) is no sign of this one.
  stale = _mtime(done_marker)
  t0 = time.perf_counter()
  t_done: float | None = None
  timed_out = lingered = False
  with open(log, "w") as f:
    f.write(f"$ {shown}\n")
    f.flush()
    proc = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, cwd=ROOT, env=env,
                            start_new_session=True)
    while True:
      try:
        rc = proc.wait(timeout=POLL_S)
        break
      except subprocess.TimeoutExpired:
        pass
      now = time.perf_counter()
      if t_done is None and _mtime(done_marker) not in (None, stale):
        t_done = now
        if on_done is not None:
          on_done()
      if (t_done is not None and now - t_done >= grace) or now - t0 >= budget:
        # Done but not exiting (its outputs are copied already), or out of its budget.
        _kill(proc)
        rc = proc.returncode
        lingered, timed_out = t_done is not None, t_done is None
        break
  rec["wall_s"] = time.perf_counter() - t0
  rec["exit_code"] = rc
  if t_done is not None:
    rec["done_s"] = t_done - t0
  if lingered:
    rec["status"] = "ok"
    rec["note"] = (f"{done_marker.name} written at {t_done - t0:.1f} s; the process had not "
                   f"exited {min(grace, rec['wall_s'] - rec['done_s']):.0f} s later and "
                   "was stopped")
  elif timed_out:
    rec["status"] = f"ran out of its budget ({budget:.0f} s)"
  elif rc == 0:
    rec["status"] = "ok"
  else:
    rec["status"] = f"failed (exit {rc})"
    rec["error"] = _last_error(log)
  memory = _read_json(memory_json) or {}
  rec["peak_gpu_bytes"] = memory.get("peak_bytes_in_use")
  rec["memory_note"] = memory.get("note") or (None if memory else "not recorded")
  print(f"[{name}] {rec['status']} in {rec['wall_s']:.1f} s"
        + (f" ({rec['note']})" if rec.get("note") else "")
        + (f": {rec['error']}" if rec.get("error") else ""), flush=True)
  return rec


def _mtime(path: pathlib.Path | None) -> float | None:
  """``path``'s modification time, ``None`` where there is no such file."""
  try:
    return None if path is None else path.stat().st_mtime_ns
  except OSError:
    return None


def _read_json(path: pathlib.Path) -> dict[str, Any] | None:
  try:
    return json.loads(pathlib.Path(path).read_text())
  except (OSError, ValueError):
    return None


def _read_csv(path: pathlib.Path) -> list[dict[str, str]] | None:
  try:
    with open(path, newline="") as f:
      return list(csv.DictReader(f))
  except OSError:
    return None


def _copy_main(main_dir: pathlib.Path, dest: pathlib.Path) -> None:
  """The main job's compact files (:data:`MAIN_FILES`) into ``dest``."""
  dest.mkdir(parents=True, exist_ok=True)
  for fname in MAIN_FILES:
    if (main_dir / fname).is_file():
      shutil.copy2(main_dir / fname, dest / fname)


def run_stages(args: argparse.Namespace, out: pathlib.Path) -> dict[str, dict[str, Any]]:
  """Run the selected stages in order; their records."""
  mode = "small" if args.small else "full"
  budgets = dict(BUDGETS[mode])
  for key, value in (args.budget or []):
    budgets[key] = value
  deadline = args.deadline if args.deadline is not None else budgets["deadline"]
  work = pathlib.Path(args.work_dir or tempfile.mkdtemp(prefix="gpu_suite_")).resolve()
  work.mkdir(parents=True, exist_ok=True)
  cache = pathlib.Path(args.compile_cache or work / "jax_cache").resolve()
  env = dict(os.environ)
  env.setdefault("MPLBACKEND", "Agg")
  env["PYTHONUNBUFFERED"] = "1"
  main_dir = work / "main"
  checkpoint = args.checkpoint or str(main_dir / "checkpoint")
  backend = args.backend or ("auto" if args.small else "mjx")
  targets = {
      "main": ["-m", "mjx_musc.cli",
               *(small_main_overrides() if args.small else FULL_MAIN),
               "experiment.video.enabled=false",
               f"backend={backend}", f"run.jax_cache_dir={cache}", f"run.dir={main_dir}",
               *args.main_override],
      "ablation": [str(ROOT / "benchmarks" / "ablation.py"),
                   *(SMALL_ABLATION if args.small else FULL_ABLATION),
                   "--checkpoint", checkpoint, "--no-compile-probe", "--compile-cache",
                   str(cache), "--quiet", "--json", str(out / "stages" / "ablation.json")],
      "rollout": [str(ROOT / "benchmarks" / "rollout.py"),
                  *(SMALL_ROLLOUT if args.small else FULL_ROLLOUT),
                  "--compile-cache", str(cache), "--json", str(out / "stages" / "rollout.json")],
  }
  # What each stage writes last: its work is then complete (run_stage's done_marker).
  markers = {"main": main_dir / "COMPLETE", "ablation": out / "stages" / "ablation.json",
             "rollout": out / "stages" / "rollout.json"}
  todo = [s for s in STAGES if s in args.stages]
  print(f"gpu_suite ({mode}): stages {todo}, deadline {deadline:.0f} s, work directory "
        f"{work}, compilation cache {cache}", flush=True)
  t0 = time.perf_counter()
  records: dict[str, dict[str, Any]] = {}
  try:
    for i, name in enumerate(todo):
      # What is left minus the later stages' nominal budgets: a stage that ends early
      # leaves its time to the later ones; none runs past the deadline.
      left = deadline - (time.perf_counter() - t0)
      budget = max(left - sum(budgets[s] for s in todo[i + 1:]), min(budgets[name], left))
      if name == "ablation" and not pathlib.Path(checkpoint).is_dir():
        records[name] = {"command": " ".join(["python", *targets[name]]),
                         "status": f"skipped (no checkpoint at {checkpoint})", "wall_s": 0.0}
        print(f"[{name}] {records[name]['status']}", flush=True)
        continue
      # The main job's files are copied as soon as its COMPLETE marker is written (a
      # process slow to exit cannot lose them) and again when it has ended (FAILED, or a
      # stage stopped mid-run: whatever it wrote).
      copy = (lambda: _copy_main(main_dir, out / "main")) if name == "main" else None
      records[name] = run_stage(name, targets[name], budget, out, env,
                                done_marker=markers[name], on_done=copy,
                                grace=DONE_GRACE_S[mode])
      if copy is not None:
        copy()
  finally:
    # Kept where a stage did not end well: its checkpoint lets a rerun of the later stages
    # (--stages ablation rollout --checkpoint <work>/main/checkpoint) skip the main job.
    ok = len(records) == len(todo) and all(r.get("status") == "ok" for r in records.values())
    keep = bool(args.keep_work or args.work_dir or not ok)
    if keep:
      print(f"work directory kept: {work}", flush=True)
    else:
      shutil.rmtree(work, ignore_errors=True)
  for name in STAGES:
    records.setdefault(name, {"status": "not requested (--stages)"})
  records["_suite"] = {"wall_s": time.perf_counter() - t0, "deadline_s": deadline,
                       "budgets_s": budgets, "work_dir": str(work),
                       "work_kept": keep,
                       "compile_cache": str(cache), "backend": backend}
  return records


# --------------------------------------------------------------------------- results


def _finite(x: Any) -> bool:
  return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def main_results(out: pathlib.Path) -> dict[str, Any] | None:
  """What the suite reads from the main job's ``metrics.json``."""
  m = _read_json(out / "main" / "metrics.json")
  if m is None:
    return None
  teach = m.get("teaching") or {}
  test = (m.get("mae") or {}).get("test") or {}
  return {"device": m.get("device"), "platform": m.get("backend"),
          "rollout_backend": m.get("rollout_backend"), "total_s": m.get("total_s"),
          "stage_s": m.get("stage_s"), "teaching_seconds": teach.get("seconds"),
          "rollouts": teach.get("rollouts"), "physics_steps": teach.get("physics_steps"),
          "physics_steps_per_s_with_compiles": teach.get("physics_steps_per_s"),
          "est_mean_deg": test.get("est_mean_deg"),
          "original_posture_error_mean_deg": original_error(m),
          "excluded_teachings": (len(m["excluded_teachings"]) if "excluded_teachings" in m
                                 else None),
          "ranking": m.get("ranking")}


def ablation_results(out: pathlib.Path) -> dict[str, Any] | None:
  """What the suite reads from ``stages/ablation.json``."""
  a = _read_json(out / "stages" / "ablation.json")
  if a is None:
    return None
  meta, cfg, mjx = a.get("meta") or {}, a.get("config") or {}, a.get("mjx") or {}
  first, second = mjx.get("first") or {}, mjx.get("second") or {}
  c_all = next((r for r in a.get("c") or [] if r.get("threads") == meta.get("cpu_count")), None)
  steps = (cfg.get("rollouts") or 0) * (cfg.get("physics_steps_per_rollout") or 0)
  return {"device": meta.get("device_kind"), "platform": meta.get("platform"),
          "status": mjx.get("status"), "teachings": cfg.get("teachings"),
          "methods": cfg.get("methods"), "rollouts": cfg.get("rollouts"),
          "physics_steps": steps or None, "paper_scale": (a.get("goals") or {}).get("paper_scale"),
          "steady_s": second.get("total_s"), "compile_plus_run_s": first.get("total_s"),
          "steady_stage_s": second.get("seconds"),
          "steady_physics_steps_per_s": second.get("physics_steps_per_s"),
          "c_threads": c_all.get("threads") if c_all else None,
          "c_teachings": a.get("c_teachings"),
          "c_physics_steps_per_s": c_all.get("physics_steps_per_s") if c_all else None,
          "ratio_mjx_to_c": a.get("ratio_mjx_to_c"),
          "ratio_steps_mjx_to_c": a.get("ratio_steps_mjx_to_c"),
          "nonfinite_first": (first.get("nonfinite_teachings") or {}).get("count"),
          "nonfinite_second": (second.get("nonfinite_teachings") or {}).get("count"),
          "c_nonfinite_rollouts": (sum(r.get("nonfinite_rollouts", 0) for r in a.get("c") or [])
                                   if a.get("c") else None),
          "summary": a.get("summary"), "versions": meta.get("versions")}


def rollout_results(out: pathlib.Path) -> dict[str, Any] | None:
  """What the suite reads from ``stages/rollout.json``."""
  r = _read_json(out / "stages" / "rollout.json")
  if r is None:
    return None
  meta = r.get("meta") or {}
  rows = [{k: row.get(k) for k in ("impl", "batch", "threads", "status", "compile_s",
                                   "wall_s", "steps_per_s", "nonfinite")}
          for row in r.get("results") or []]
  best_mjx, best_c = r.get("best_mjx") or {}, r.get("best_c") or {}
  return {"device": meta.get("device_kind"), "platform": meta.get("platform"),
          "cpu": meta.get("cpu"), "cpu_count": meta.get("cpu_count"),
          "physics_steps_per_rollout": meta.get("physics_steps"), "rows": rows,
          "best_mjx_steps_per_s": best_mjx.get("steps_per_s"),
          "best_mjx_batch": best_mjx.get("batch"),
          "best_c_steps_per_s": best_c.get("steps_per_s"), "best_c_batch": best_c.get("batch"),
          "c_threads": best_c.get("threads"), "ratio_mjx_to_c": r.get("ratio_best_mjx_to_c"),
          "nonfinite_scenarios": (sum(x["nonfinite"] or 0 for x in rows if x["impl"] == "mjx")
                                  if any(x["impl"] == "mjx" and x["nonfinite"] is not None
                                         for x in rows) else None),
          "versions": meta.get("versions")}


def original_error(metrics: dict[str, Any]) -> float | None:
  """The original motion's mean ``‖θ_orig − θ_ref‖`` (deg) of a comparison run's
  ``metrics.json``: the physics check's, else the diagnostics' mean over limiter settings."""
  for rep in metrics.get("physics_check") or []:
    if rep.get("what") == "original motion" and _finite(rep.get("posture_error_mean_deg")):
      return float(rep["posture_error_mean_deg"])
  vals = [d.get("original_vs_theta_ref_deg") for d in (metrics.get("diagnostics") or {}).values()
          if isinstance(d, dict)]
  vals = [v for v in vals if _finite(v)]
  return sum(vals) / len(vals) if vals else None


# ---------------------------------------------------------------------------- checks


def _check(status: str, **kw: Any) -> dict[str, Any]:
  return {"status": status, **kw}


def check_finite(main: dict | None, abl: dict | None, roll: dict | None,
                 stages: dict[str, dict[str, Any]]) -> dict[str, Any]:
  """No non-finite teaching (or rollout scenario) in any stage that reported."""
  parts: dict[str, int] = {}
  if main is not None and main.get("excluded_teachings") is not None:
    parts["main: excluded teachings"] = main["excluded_teachings"]
  err = stages.get("main", {}).get("error") or ""
  if "simulation failed" in err:  # the CLI's exit 3 on a non-finite rollout
    parts["main: non-finite rollout (exit 3)"] = 1
  if abl is not None:
    for key, label in (("nonfinite_first", "ablation: first call's teachings"),
                       ("nonfinite_second", "ablation: second call's teachings"),
                       ("c_nonfinite_rollouts", "ablation: C baseline rollouts")):
      if abl.get(key) is not None:
        parts[label] = abl[key]
  if roll is not None and roll.get("nonfinite_scenarios") is not None:
    parts["rollout: MJX scenarios"] = roll["nonfinite_scenarios"]
  if not parts:
    return _check("not run (no stage reported)", components={})
  bad = {k: v for k, v in parts.items() if v}
  return _check("failed" if bad else "passed", components=parts,
                detail=("non-finite: " + ", ".join(f"{k} {v}" for k, v in bad.items())) if bad
                else f"0 non-finite in {len(parts)} counts")


def check_original(main: dict | None, ref: dict | None, tol: float) -> dict[str, Any]:
  """The original motion's mean posture error within ``tol`` of the reference's."""
  value = main.get("original_posture_error_mean_deg") if main else None
  refv = original_error(ref) if ref else None
  if value is None or refv is None:
    return _check("not run (" + ("no main job metrics" if value is None else
                                 "no reference value") + ")", value_deg=value,
                  reference_deg=refv, tolerance_deg=tol)
  diff = abs(value - refv)
  return _check("passed" if diff <= tol else "failed", value_deg=value, reference_deg=refv,
                difference_deg=diff, tolerance_deg=tol,
                detail=f"|{value:.3f}° − {refv:.3f}° (reference)| = {diff:.3f}° "
                       f"(tolerance {tol:g}°)")


def check_est(main: dict | None, max_deg: float) -> dict[str, Any]:
  """The MAE trained in the run: test EST ≤ ``max_deg``."""
  value = main.get("est_mean_deg") if main else None
  if not _finite(value):
    return _check("not run (no EST in the main job's metrics)", value_deg=value,
                  max_deg=max_deg)
  return _check("passed" if value <= max_deg else "failed", value_deg=value, max_deg=max_deg,
                detail=f"EST {value:.3f}° (bound {max_deg:g}°)")


def _ranks(rows: Sequence[dict[str, Any]]) -> dict[str, dict[str, int]]:
  out: dict[str, dict[str, int]] = {}
  for r in rows:
    out.setdefault(str(r["limiter"]), {})[str(r["method"])] = int(float(r["rank"]))
  return out


def check_orderings(gpu_rows: Sequence[dict] | None, ref_rows: Sequence[dict] | None
                    ) -> dict[str, Any]:
  """Pairs of methods ranked apart by the reference must not be ranked the other way."""
  if not gpu_rows or not ref_rows:
    return _check("not run (" + ("no E table from the main job" if not gpu_rows
                                 else "no reference E table") + ")")
  g, r = _ranks(gpu_rows), _ranks(ref_rows)
  per: dict[str, Any] = {}
  reversed_all: list[str] = []
  for lim in sorted(set(g) & set(r)):
    names = [m for m in r[lim] if m in g[lim]]
    counts = {"agree": 0, "tied_here": 0, "separated_here": 0, "tied_both": 0, "reversed": 0}
    rev = []
    for i, a in enumerate(names):
      for b in names[i + 1:]:
        sr = (r[lim][a] > r[lim][b]) - (r[lim][a] < r[lim][b])
        sg = (g[lim][a] > g[lim][b]) - (g[lim][a] < g[lim][b])
        if sr and sg == -sr:
          counts["reversed"] += 1
          better, worse = (a, b) if sr < 0 else (b, a)
          rev.append(f"{lim}: reference {better} > {worse}, here {worse} > {better}")
        elif sr and sg == sr:
          counts["agree"] += 1
        elif sr:
          counts["tied_here"] += 1
        elif sg:
          counts["separated_here"] += 1
        else:
          counts["tied_both"] += 1
    per[lim] = {**counts, "ranks": g[lim], "reference_ranks": r[lim]}
    reversed_all += rev
  if not per:
    return _check("not run (no common limiter setting)")
  agree = sum(p["agree"] for p in per.values())
  ordered = agree + sum(p["tied_here"] + p["reversed"] for p in per.values())
  return _check("failed" if reversed_all else "passed", per_limiter=per, reversed=reversed_all,
                detail=(f"{len(reversed_all)} reversed pair(s): " + "; ".join(reversed_all[:6])
                        if reversed_all else
                        f"{agree} of {ordered} pairs ordered by the reference ordered alike, "
                        "none reversed"))


def evaluate(out: pathlib.Path, stages: dict[str, dict[str, Any]], args: argparse.Namespace,
             mode: str) -> dict[str, Any]:
  """Read the stage outputs, run the checks, compute goals and the exit status."""
  main, abl, roll = main_results(out), ablation_results(out), rollout_results(out)
  ref_dir = pathlib.Path(args.cpu_reference)
  ref = _read_json(ref_dir / "metrics.json")
  use_ref = args.reference_checks == "on" or (args.reference_checks == "auto" and mode == "full")
  checks = {"finite": check_finite(main, abl, roll, stages)}
  if use_ref:
    checks["original_motion"] = check_original(main, ref, args.original_tol_deg)
    checks["est"] = check_est(main, args.max_est_deg)
    checks["e_orderings"] = check_orderings(_read_csv(out / "main" / "E_table.csv"),
                                            _read_csv(ref_dir / "E_table.csv"))
  else:
    why = NA_SMALL if args.reference_checks == "auto" else "not run (--reference-checks off)"
    for name in ("original_motion", "est", "e_orderings"):
      checks[name] = _check(why)
  na = mode == "small"

  def goal(value: Any, target: float, le: bool, valid: bool = True) -> dict[str, Any]:
    met = None if (na or not valid or not _finite(value)) else (
        value <= target if le else value >= target)
    return {"value": value, "goal": (f"≤ {target:g}" if le else f"≥ {target:g}"),
            "met": met}

  goals = {
      "ablation_steady_s": goal(abl and abl.get("steady_s"), GOAL_ABLATION_S, True,
                                bool(abl and abl.get("paper_scale"))),
      "rollout_steps_per_s": goal(roll and roll.get("best_mjx_steps_per_s"), GOAL_STEPS_PER_S,
                                  False),
      "ratio_vs_c_all_cores": goal(roll and roll.get("ratio_mjx_to_c"), GOAL_RATIO, False),
      "ablation_steps_per_s": goal(abl and abl.get("steady_physics_steps_per_s"),
                                   GOAL_STEPS_PER_S, False),
      "ablation_ratio_vs_c_all_cores": goal(abl and abl.get("ratio_mjx_to_c"), GOAL_RATIO,
                                            False),
  }
  card = next((x.get("device") for x in (roll, abl, main) if x and x.get("device")), None)
  platform = next((x.get("platform") for x in (roll, abl, main) if x and x.get("platform")),
                  None)
  failed = [k for k, c in checks.items() if c["status"] == "failed"]
  stage_bad = [s for s in STAGES if stages.get(s, {}).get("status") not in ("ok", None)
               and not str(stages[s]["status"]).startswith("not requested")]
  exit_code = 1 if failed else (3 if stage_bad else 0)
  suite = stages.get("_suite", {})
  return {
      "suite": {"mode": mode, "date": args.date, "argv": args.argv, **suite,
                "host_cpu": cpu_name(), "host_cpu_count": os.cpu_count(),
                "versions": (roll or {}).get("versions") or (abl or {}).get("versions")
                or package_versions(("mujoco", "mujoco-mjx", "numpy")),
                "cpu_reference": str(ref_dir)},
      "card": card, "platform": platform,
      "stages": {s: stages.get(s, {}) for s in STAGES},
      "peak_gpu_bytes": {s: stages.get(s, {}).get("peak_gpu_bytes") for s in STAGES},
      "main": main, "ablation": abl, "rollout": roll,
      "goals": goals, "checks": checks,
      "headline": {"rollout_steps_per_s": (roll or {}).get("best_mjx_steps_per_s"),
                   "rollout_best_batch": (roll or {}).get("best_mjx_batch"),
                   "ratio_vs_c_all_cores": (roll or {}).get("ratio_mjx_to_c"),
                   "ablation_steady_s": (abl or {}).get("steady_s"),
                   "card": card, "date": args.date},
      "failed_checks": failed, "failed_stages": stage_bad,
      "passed": not failed and not stage_bad, "exit_code": exit_code,
  }


# --------------------------------------------------------------------------- outputs


def _f(v: Any, spec: str = ".3g") -> str:
  return "–" if not _finite(v) else format(v, spec)


def _mib(v: Any) -> str:
  return "null" if not _finite(v) else f"{v / 2**20:,.0f} MiB"


def tables_md(s: dict[str, Any]) -> str:
  """The summary as Markdown tables."""
  L = [f"# GPU suite ({s['suite']['mode']}), {s['suite']['date']}", "",
       f"Card: **{s['card']}** (platform {s['platform']}); host CPU {s['suite']['host_cpu']}, "
       f"{s['suite']['host_cpu_count']} cores. Suite wall time "
       f"{_f(s['suite'].get('wall_s'), '.1f')} s (deadline {_f(s['suite'].get('deadline_s'), '.0f')} s).",
       "", "## Headline", "", "| metric | value | goal | met |", "|---|---:|---|---|"]
  for k, g in s["goals"].items():
    L.append(f"| {k} | {_f(g['value'])} | {g['goal']} | "
             f"{'n/a' if g['met'] is None else ('yes' if g['met'] else '**no**')} |")
  L += ["", "## Stages", "", "| stage | status | wall s | budget s | peak GPU memory |",
        "|---|---|---:|---:|---:|"]
  for name, r in s["stages"].items():
    L.append(f"| {name} | {r.get('status')} | {_f(r.get('wall_s'), '.1f')} | "
             f"{_f(r.get('budget_s'), '.0f')} | {_mib(r.get('peak_gpu_bytes'))} |")
  L += ["", "## Validity checks", "", "| check | status | detail |", "|---|---|---|"]
  for name, c in s["checks"].items():
    L.append(f"| {name} | {c['status']} | {c.get('detail', '')} |")
  m = s.get("main")
  if m:
    L += ["", "## Main job", "",
          f"{m.get('rollouts')} rollouts ({_f(m.get('physics_steps'))} physics steps) on "
          f"{m.get('device')}, {m.get('rollout_backend')} rollouts; total "
          f"{_f(m.get('total_s'), '.1f')} s; EST {_f(m.get('est_mean_deg'), '.3f')}°; original "
          f"motion {_f(m.get('original_posture_error_mean_deg'), '.3f')}° off θ_ref; "
          f"{_f(m.get('physics_steps_per_s_with_compiles'))} physics steps/s in the rollout "
          "stages (compiles included).", "", "| stage | s |", "|---|---:|"]
    for k, v in (m.get("stage_s") or {}).items():
      L.append(f"| {k} | {_f(v, '.1f')} |")
    for lim, text in (m.get("ranking") or {}).items():
      L.append(f"\nRanking, limiter {lim}: {text}")
  a = s.get("ablation")
  if a:
    L += ["", "## Ablation benchmark", "",
          f"{a.get('teachings')} teachings × {len(a.get('methods') or [])} methods, "
          f"{a.get('rollouts')} rollouts ({_f(a.get('physics_steps'))} physics steps).", "",
          "| run | s | physics steps/s |", "|---|---:|---:|",
          f"| MJX compile + run | {_f(a.get('compile_plus_run_s'), '.2f')} | – |",
          f"| MJX after compilation | {_f(a.get('steady_s'), '.2f')} | "
          f"{_f(a.get('steady_physics_steps_per_s'))} |",
          f"| C, {a.get('c_threads')} threads ({a.get('c_teachings')} teachings' rows) | – | "
          f"{_f(a.get('c_physics_steps_per_s'))} |", "",
          f"MJX / C (teachings × methods × limiter per s): {_f(a.get('ratio_mjx_to_c'))}×."]
    if a.get("steady_stage_s"):
      L.append("Steady-state stages: " + ", ".join(f"{k} {_f(v, '.2f')} s"
                                                  for k, v in a["steady_stage_s"].items()) + ".")
  r = s.get("rollout")
  if r:
    L += ["", "## Rollout throughput", "",
          f"{r.get('physics_steps_per_rollout')} physics steps per rollout.", "",
          "| impl | batch | threads | compile s | wall s | physics steps/s | non-finite | status |",
          "|---|---:|---:|---:|---:|---:|---:|---|"]
    for row in r["rows"]:
      L.append(f"| {row['impl']} | {row['batch']} | {row['threads'] or '–'} | "
               f"{_f(row['compile_s'], '.1f')} | {_f(row['wall_s'], '.4f')} | "
               f"{_f(row['steps_per_s'])} | {row['nonfinite'] if row['nonfinite'] is not None else '–'} "
               f"| {row['status']} |")
    L.append(f"\nBest MJX / best C on all cores: {_f(r.get('ratio_mjx_to_c'))}×.")
  return "\n".join(L) + "\n"


def rollout_figure(s: dict[str, Any], path: pathlib.Path) -> bool:
  """Physics steps/s against batch, MJX and C on all cores; False where nothing to plot."""
  r = s.get("rollout")
  if not r or not any(_finite(x["steps_per_s"]) for x in r["rows"]):
    return False
  import matplotlib
  matplotlib.use("Agg")
  from matplotlib.figure import Figure

  fig = Figure(figsize=(6.4, 4.2), layout="constrained")
  ax = fig.subplots()
  for impl, label, marker in (("mjx", f"MJX ({s['card']})", "o"),
                              ("c", f"C MuJoCo, {r.get('c_threads')} threads", "s")):
    pts = sorted((x["batch"], x["steps_per_s"]) for x in r["rows"]
                 if x["impl"] == impl and _finite(x["steps_per_s"])
                 and (impl == "mjx" or x["threads"] == r.get("cpu_count")))
    if pts:
      ax.plot(*zip(*pts), marker=marker, label=label)
  ax.axhline(GOAL_STEPS_PER_S, color="grey", ls="--", lw=1, label="goal 1e7 steps/s")
  batches = sorted({x["batch"] for x in r["rows"] if _finite(x["steps_per_s"])})
  ax.set_xscale("log", base=2)
  ax.set_xticks(batches, [f"{b:,}" for b in batches])
  ax.minorticks_off()
  ax.set(yscale="log", xlabel="batch (rollouts per call)",
         ylabel="physics steps/s",
         title=f"rollout throughput ({s['suite']['mode']}, {s['suite']['date'][:10]})")
  ax.legend(fontsize=8)
  fig.savefig(path, dpi=110)
  return True


def write_outputs(out: pathlib.Path, s: dict[str, Any]) -> None:
  """summary.json, tables.md, the figure."""
  fig = out / "rollout_steps_per_s.png"
  s["files"] = {"summary": "summary.json", "tables": "tables.md",
                "figure": fig.name if rollout_figure(s, fig) else None,
                "logs": sorted(str(p.relative_to(out)) for p in (out / "logs").glob("*.log")),
                "stages": sorted(str(p.relative_to(out)) for p in (out / "stages").glob("*.json")),
                "main": sorted(str(p.relative_to(out)) for p in (out / "main").glob("*"))}
  (out / "summary.json").write_text(json.dumps(s, indent=2, default=str))
  (out / "tables.md").write_text(tables_md(s))


def record(s: dict[str, Any], path: pathlib.Path) -> None:
  """The committed headline: ``docs/benchmarks/gpu_suite.json``."""
  h = s["headline"]
  rec = {"rollout_steps_per_s": h["rollout_steps_per_s"],
         "rollout_best_batch": h["rollout_best_batch"],
         "ratio_vs_c_all_cores": h["ratio_vs_c_all_cores"],
         "ablation_steady_s": h["ablation_steady_s"], "card": h["card"], "date": h["date"],
         "host_cpu": s["suite"]["host_cpu"], "host_cpu_count": s["suite"]["host_cpu_count"],
         "ablation_physics_steps": (s.get("ablation") or {}).get("physics_steps"),
         "ablation_ratio_vs_c_all_cores": (s.get("ablation") or {}).get("ratio_mjx_to_c"),
         "peak_gpu_bytes": s["peak_gpu_bytes"],
         "stage_wall_s": {k: v.get("wall_s") for k, v in s["stages"].items()},
         "goals_met": {k: g["met"] for k, g in s["goals"].items()},
         "checks": {k: c["status"] for k, c in s["checks"].items()},
         "passed": s["passed"], "versions": s["suite"]["versions"], "argv": s["suite"]["argv"]}
  path.parent.mkdir(parents=True, exist_ok=True)
  path.write_text(json.dumps(rec, indent=2) + "\n")
  print(f"recorded {path}" + ("" if s["passed"] else " (NOTE: the suite did not pass)"))


def print_summary(s: dict[str, Any]) -> None:
  print("\n=== gpu_suite summary ===")
  print(f"card: {s['card']} ({s['platform']}); mode {s['suite']['mode']}")
  for name, r in s["stages"].items():
    print(f"  stage {name:<9} {r.get('status')}  {_f(r.get('wall_s'), '.1f')} s  "
          f"peak GPU memory {_mib(r.get('peak_gpu_bytes'))}")
  for k, g in s["goals"].items():
    print(f"  goal {k:<30} {_f(g['value']):>9} ({g['goal']}): "
          f"{'n/a' if g['met'] is None else ('met' if g['met'] else 'NOT met')}")
  for k, c in s["checks"].items():
    print(f"  check {k:<16} {c['status'].upper() if c['status'] == 'failed' else c['status']}"
          + (f" — {c['detail']}" if c.get("detail") else ""))
  print(f"exit status {s['exit_code']}" + (f" (failed checks: {s['failed_checks']})"
                                           if s["failed_checks"] else "")
        + (f" (stages not ok: {s['failed_stages']})" if s["failed_stages"] else ""))


# ------------------------------------------------------------------------------- CLI


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
  p = argparse.ArgumentParser(
      description="The GPU benchmark suite: main job at 4096 teachings (MAE trained in the "
                  "run), the ablation benchmark on its checkpoint, rollout throughput; peak "
                  "GPU memory per stage; validity checks against the CPU run.")
  p.add_argument("--out", type=str, default=None,
                 help="output directory (default gpu_suite_<mode>_<date>; with --recheck: "
                      "the rechecked directory)")
  p.add_argument("--small", action="store_true",
                 help="shrink every stage to run on a CPU in a few minutes (checks against "
                      "the CPU run: not applicable)")
  p.add_argument("--record", action="store_true",
                 help=f"also write {RECORD_PATH.relative_to(ROOT)} (not with --small)")
  p.add_argument("--record-path", type=str, default=str(RECORD_PATH), help=argparse.SUPPRESS)
  p.add_argument("--recheck", type=str, default=None, metavar="DIR",
                 help="redo the checks, tables and figure of a suite directory; run nothing")
  p.add_argument("--stages", nargs="+", choices=STAGES, default=list(STAGES),
                 help="stages to run (default all; the ablation needs the main job's "
                      "checkpoint or --checkpoint)")
  p.add_argument("--checkpoint", type=str, default=None,
                 help="MAE checkpoint for the ablation (default: the main job's)")
  p.add_argument("--backend", type=str, default=None,
                 help="the main job's backend= (default mjx; with --small auto, which is C "
                      "MuJoCo on a CPU: MJX compiles would take minutes there)")
  p.add_argument("--main-override", nargs="*", default=[], metavar="KEY=VALUE",
                 help="further Hydra overrides of the main job")
  p.add_argument("--cpu-reference", type=str, default=str(CPU_REFERENCE),
                 help="CPU reference run directory (metrics.json, E_table.csv; default "
                      "docs/runs/comparison_cpu)")
  p.add_argument("--reference-checks", choices=("auto", "on", "off"), default="auto",
                 help="checks against the CPU run and the EST bound (auto: on, except "
                      "with --small)")
  p.add_argument("--original-tol-deg", type=float, default=ORIGINAL_TOL_DEG,
                 help=f"original motion's tolerance against the reference (default "
                      f"{ORIGINAL_TOL_DEG})")
  p.add_argument("--max-est-deg", type=float, default=MAX_EST_DEG,
                 help=f"largest test EST of the MAE (default {MAX_EST_DEG})")
  p.add_argument("--deadline", type=float, default=None,
                 help="seconds for all stages (default 530; --small 1500); a stage's budget "
                      "is what is left minus the later stages' budgets")
  p.add_argument("--budget", nargs=2, action="append", metavar=("STAGE", "SECONDS"),
                 help="a stage's nominal budget (repeatable; defaults: main 340, ablation "
                      "175, rollout 115; --small 700, 500, 300)")
  p.add_argument("--compile-cache", type=str, default=None,
                 help="persistent JAX compilation cache shared by the stages (default: a "
                      "fresh one in the work directory, so compile times are a first run's)")
  p.add_argument("--work-dir", type=str, default=None,
                 help="directory for the main job's full run (default: a temporary one, "
                      "deleted at the end)")
  p.add_argument("--keep-work", action="store_true",
                 help="keep the temporary work directory (kept anyway when a stage did not "
                      "end ok)")
  p.add_argument("--archive", type=str, default=None, metavar="PATH",
                 help="also pack the suite directory (and the --record file) into one "
                      ".tar.gz at PATH: for machines that return only a few files")
  args = p.parse_args(argv)
  if args.small and args.record:
    p.error("--record records a real run only, not --small")
  if args.budget:
    parsed = []
    for stage, sec in args.budget:
      if stage not in STAGES:
        p.error(f"--budget: unknown stage {stage!r} (one of {', '.join(STAGES)})")
      try:
        parsed.append((stage, float(sec)))
      except ValueError:
        p.error(f"--budget {stage}: {sec!r} is not a number")
    args.budget = parsed
  if args.recheck and not (pathlib.Path(args.recheck) / "summary.json").is_file():
    p.error(f"--recheck: no summary.json in {args.recheck}")
  args.argv = list(sys.argv[1:] if argv is None else argv)
  return args


def main(argv: list[str] | None = None) -> int:
  """Run the suite (or recheck a directory); print and write the summary; the exit status."""
  argv = list(sys.argv[1:] if argv is None else argv)
  if argv[:1] == ["--_wrap"]:  # a stage process (run_stage)
    return run_wrapped(argv[1], argv[3:])
  args = parse_args(argv)
  if args.recheck:
    out = pathlib.Path(args.out or args.recheck).resolve()
    old = _read_json(pathlib.Path(args.recheck) / "summary.json") or {}
    if out != pathlib.Path(args.recheck).resolve():
      shutil.copytree(args.recheck, out, dirs_exist_ok=False)
    mode = old.get("suite", {}).get("mode", "full")
    args.date = old.get("suite", {}).get("date")
    stages = dict(old.get("stages", {}))
    stages["_suite"] = {k: v for k, v in old.get("suite", {}).items()
                        if k not in ("mode", "date", "argv", "host_cpu", "host_cpu_count",
                                     "versions", "cpu_reference")}
    stages["_suite"]["rechecked_with"] = args.argv
    args.argv = old.get("suite", {}).get("argv", args.argv)
  else:
    mode = "small" if args.small else "full"
    args.date = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    out = pathlib.Path(args.out or f"gpu_suite_{mode}_{time.strftime('%Y%m%d_%H%M%S')}")
    out = out.resolve()
    if (out / "summary.json").exists():
      print(f"gpu_suite: {out} already holds a suite's results; choose another --out",
            file=sys.stderr)
      return 2
    for sub in ("logs", "stages", "main"):
      (out / sub).mkdir(parents=True, exist_ok=True)
    stages = run_stages(args, out)
  if mode == "small" and args.record:
    print("gpu_suite: --record: not for a --small run", file=sys.stderr)
    return 2
  summary = evaluate(out, stages, args, mode)
  write_outputs(out, summary)
  print_summary(summary)
  print(f"results: {out}")
  if args.record:
    record(summary, pathlib.Path(args.record_path))
  if args.archive:
    archive(pathlib.Path(args.archive), out,
            pathlib.Path(args.record_path) if args.record else None)
  return summary["exit_code"]


def archive(path: pathlib.Path, out: pathlib.Path, record_file: pathlib.Path | None) -> None:
  """Pack ``out`` (as its own name) and the record file into the ``.tar.gz`` ``path``,
  written beside it and renamed, so a half-written archive never looks complete."""
  import tarfile

  path = path.resolve()
  path.parent.mkdir(parents=True, exist_ok=True)
  tmp = path.with_name(path.name + ".partial")
  with tarfile.open(tmp, "w:gz") as tar:
    tar.add(out, arcname=out.name)
    if record_file is not None and record_file.is_file():
      tar.add(record_file, arcname=record_file.name)
  tmp.replace(path)
  print(f"archive: {path} ({path.stat().st_size / 2**20:.1f} MiB)")


if __name__ == "__main__":
  sys.exit(main())
