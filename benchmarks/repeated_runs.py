#!/usr/bin/env python
"""Host memory across repeated runs in one process (issue 35 item 4).

Runs the comparison ``--runs`` times in this process, as ``experiments/beyond.py`` does
(``registry.run_experiment`` on a fresh run directory each time; the same config, or the
conditions given by ``--vary``), and records after each run the process's peak resident
set (``getrusage(RUSAGE_SELF).ru_maxrss``), its current one (``VmRSS`` in
``/proc/self/status``), the JAX arrays still alive and the compiled executables still
held. The ratio that matters is the last run's peak RSS against the first's (goal ≤ 1.2):
a process whose memory grows with each run eventually fails to ``fork`` a child (a C
compiler, ffmpeg) with ENOMEM.

  python benchmarks/repeated_runs.py --runs 5 --backend c --json docs/benchmarks/repeated_runs_c_cpu2.json
  python benchmarks/repeated_runs.py --runs 5 --backend mjx --vary experiment.seed=0,1,2,3,4
  python benchmarks/repeated_runs.py --runs 5 --backend c --no-release --tracemalloc   # before

By default each run is the tests' shrunken comparison (``tests/small_configs.py``'s shapes:
4 teachings of a 4 s motion, a tiny MAE trained in the run); ``--full`` runs the default
comparison instead (minutes each). Extra ``KEY=VALUE`` arguments go to every run.
"""

from __future__ import annotations

import argparse
import gc
import pathlib
import resource
import sys
import tempfile
import time
from collections.abc import Sequence
from typing import Any

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "notebooks"))

import common  # noqa: E402
import make_small_results  # noqa: E402

#: Peak RSS of the last run over the first's that the goal allows.
GOAL_RATIO = 1.2


def rss_mb() -> tuple[float, float]:
  """``(peak, current)`` resident set of this process in MiB (Linux)."""
  peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux
  cur = float("nan")
  try:
    for line in pathlib.Path("/proc/self/status").read_text().splitlines():
      if line.startswith("VmRSS:"):
        cur = float(line.split()[1]) / 1024.0
  except OSError:
    pass
  return peak, cur


def malloc_trim() -> bool:
  """Return the C heap's free pages to the system (glibc ``malloc_trim(0)``); False where
  there is no glibc. Measures how much of the resident set is freed-but-kept heap."""
  import ctypes
  try:
    return bool(ctypes.CDLL("libc.so.6").malloc_trim(0))
  except (OSError, AttributeError):
    return False


def live_executables() -> int:
  """Compiled executables this process's JAX backends still hold (-1 where unknown)."""
  import jax
  try:
    return sum(len(b.live_executables()) for b in jax._src.xla_bridge.backends().values())
  except Exception:  # noqa: BLE001 - an internal API: report unknown, not fail
    return -1


def small_overrides() -> list[str]:
  """The tests' shrunken comparison (tests/small_configs.py) with the tiny MAE."""
  return (["run.jax_cache_dir=null", "experiment.n_teachings=4"] + make_small_results.MOTION
          + make_small_results.TINY_MAE + ["experiment.video.enabled=false"])


def repeated_runs(n_runs: int, overrides: Sequence[str], vary: Sequence[str] = (),
                  *, work_dir: str | pathlib.Path | None = None, quiet: bool = True,
                  trim: bool = False) -> list[dict[str, Any]]:
  """Run the comparison ``n_runs`` times in this process; memory after each run.

  Args:
    n_runs: runs.
    overrides: ``KEY=VALUE`` for every run (besides its own ``run.dir``).
    vary: one ``KEY=VALUE`` per run (cycled), e.g. a seed per run; empty: identical runs.
    work_dir: where the run directories go (a temporary directory by default, removed).
    quiet: silence the runs' progress lines.
    trim: after each run's measurement, :func:`malloc_trim` and measure again (the next
      run then starts from the trimmed heap).

  Returns:
    one record per run: ``run``, ``wall_s``, ``peak_rss_mb``, ``rss_mb``,
    ``rss_after_trim_mb`` (with ``trim``, after :func:`malloc_trim`: what is left once
    glibc returns the freed heap; NaN without),
    ``live_arrays``, ``live_executables``.
  """
  import jax

  from mjx_musc.runners.registry import load_config, run_experiment

  tmp = None
  if work_dir is None:
    tmp = tempfile.TemporaryDirectory(prefix="repeated_runs_")
    work_dir = tmp.name
  out = []
  try:
    for i in range(n_runs):
      over = list(overrides) + ([vary[i % len(vary)]] if vary else [])
      over.append(f"run.dir={pathlib.Path(work_dir) / f'run{i}'}")
      t0 = time.perf_counter()
      run_experiment(load_config(over), overrides=over, verbose=not quiet)
      gc.collect()
      peak, cur = rss_mb()
      trimmed = float("nan")
      if trim:
        malloc_trim()  # its result says only whether pages went back
        trimmed = rss_mb()[1]
      out.append({"run": i, "wall_s": time.perf_counter() - t0, "peak_rss_mb": peak,
                  "rss_mb": cur, "rss_after_trim_mb": trimmed,
                  "live_arrays": len(jax.live_arrays()),
                  "live_executables": live_executables(),
                  "vary": vary[i % len(vary)] if vary else None})
  finally:
    if tmp is not None:
      tmp.cleanup()
  return out


def main(argv: Sequence[str] | None = None) -> int:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  p.add_argument("--runs", type=int, default=5)
  p.add_argument("--backend", choices=("c", "mjx"), default="c")
  p.add_argument("--vary", type=str, default="",
                 help="KEY=V1,V2,...: one value per run (cycled), e.g. experiment.seed=0,1,2")
  p.add_argument("--full", action="store_true", help="the default comparison, not the small one")
  p.add_argument("--no-release", action="store_true",
                 help="without runtime.release_host_memory after each run (the behaviour "
                      "before it: the growth it removes)")
  p.add_argument("--tracemalloc", action="store_true",
                 help="also trace Python's own allocations from the end of run 0 (their "
                      "growth per run, MiB, in the JSON: what is not C heap)")
  p.add_argument("--trim", action="store_true",
                 help="malloc_trim(0) after each run and measure again (freed heap vs growth)")
  p.add_argument("--json", type=str, default=None)
  p.add_argument("--verbose", action="store_true", help="the runs' progress lines")
  args, extra = p.parse_known_args(argv)
  if args.runs < 2:
    print("--runs: at least 2 (the ratio is the last run's against the first's)",
          file=sys.stderr)
    return 2
  from mjx_musc import runtime
  runtime.configure()
  if args.no_release:
    runtime.release_host_memory = lambda: False  # run_experiment looks it up per call
  vary: list[str] = []
  if args.vary:
    if "=" not in args.vary:
      print(f"--vary: KEY=V1,V2,... expected, got {args.vary!r}", file=sys.stderr)
      return 2
    key, values = args.vary.split("=", 1)
    vary = [f"{key}={v}" for v in values.split(",")]
  over = ([] if args.full else small_overrides()) + [f"backend={args.backend}"] + extra
  print(f"{args.runs} comparisons in one process, backend={args.backend}"
        f"{' (full size)' if args.full else ' (the tests small shapes)'}", flush=True)
  print(f"{'run':>4} {'wall s':>8} {'peak RSS MiB':>13} {'RSS MiB':>9} {'trimmed':>8} "
        f"{'arrays':>7} {'executables':>11}", flush=True)
  records: list[dict[str, Any]] = []

  def show(r: dict[str, Any]) -> None:
    print(f"{r['run']:>4} {r['wall_s']:>8.1f} {r['peak_rss_mb']:>13.0f} {r['rss_mb']:>9.0f} "
          f"{r['rss_after_trim_mb']:>8.0f} {r['live_arrays']:>7} {r['live_executables']:>11}",
          flush=True)

  for i in range(args.runs):  # one at a time, so each line prints as it comes
    r = repeated_runs(1, over, vary[i % len(vary):i % len(vary) + 1] if vary else (),
                      quiet=not args.verbose, trim=args.trim)[0]
    r["run"] = i
    if args.tracemalloc:
      import tracemalloc
      if i == 0:
        tracemalloc.start()
      r["python_alloc_mb"] = tracemalloc.get_traced_memory()[0] / 2**20
    records.append(r)
    show(r)
  first, last = records[0], records[-1]
  ratio = last["peak_rss_mb"] / first["peak_rss_mb"]
  cur_ratio = last["rss_mb"] / first["rss_mb"]
  ok = ratio <= GOAL_RATIO
  if args.tracemalloc and len(records) > 2:
    per_run = (records[-1]["python_alloc_mb"] - records[1]["python_alloc_mb"]) / (len(records) - 2)
    print(f"Python's own allocations: {per_run:+.2f} MiB a run after run 1 (tracemalloc)")
  print(f"peak RSS, run {last['run']} / run 0 = {ratio:.3f} (goal <= {GOAL_RATIO}: "
        f"{'met' if ok else 'MISSED'}); current RSS {cur_ratio:.3f}")
  if args.json:
    common.write_results(args.json, {
        "meta": {"devices": [str(d) for d in __import__("jax").devices()],
                 "cpu": common.cpu_name(), "versions": common.package_versions(),
                 "argv": list(sys.argv[1:] if argv is None else argv),
                 "time": time.strftime("%Y-%m-%dT%H:%M:%S%z")},
        "runs": records, "peak_ratio": ratio, "rss_ratio": cur_ratio, "goal": GOAL_RATIO})
  return 0 if ok else 1


if __name__ == "__main__":
  raise SystemExit(main())
