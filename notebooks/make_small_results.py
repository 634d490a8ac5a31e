"""Small saved results for the notebooks: a comparison run and a sweep run by the real CLI.

Runs ``mjx-musc`` (``python -m mjx_musc.cli``) twice on shrunken configs, so the notebooks
(and ``tests/test_notebooks.py``) have real run directories to read in a minute or two of
CPU time instead of the main job's minutes:

* ``<out>/comparison``: the comparison experiment (``experiment=comparison``, the
  default) with a tiny MAE trained in the run (its ``checkpoint/`` is what
  ``mae_diagnostics`` loads), 4 teachings of a 4 s motion, limiter off and on, all nine
  methods — the shapes of the tests (``tests/small_configs.py``);
* ``<out>/sweep``: ``experiment=sweep`` over ``controller.stiffness`` × ``f_max`` (2 × 2
  points), limiter on, 3 teachings (``E`` also over the first 2), methods ALL, NONE,
  THETA, the same motion and the comparison run's MAE (``experiment.mae.checkpoint``).

The numbers mean nothing (a 4-epoch MAE, a handful of teachings); the files have every
field a real run has. Usage::

  python notebooks/make_small_results.py runs/small        # -> runs/small/{comparison,sweep}
  MJX_MUSC_RUN=runs/small/comparison jupyter lab notebooks/comparison_analysis.ipynb

Completed runs already in ``<out>`` are kept (``run.resume=true``). The JAX compilation
cache is ``MJX_MUSC_JAX_CACHE`` (the CLI's ``run.jax_cache_dir``), as for any ``mjx-musc``
command.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import time
from collections.abc import Sequence

START = "[0.15,0.85,0.75,0.85,0.3]"
#: The comparison's protocol, shrunken. The tests take theirs from here
#: (tests/small_configs.py), so all share compiled programs through the persistent cache.
MOTION = ["experiment.batch_size=5", "experiment.motion.duration=4.0",
          f"experiment.motion.waypoints=[{START},[0.4,0.85,0.85,0.6,0.3]]",
          "experiment.motion.times=[1.0,3.0]", "experiment.teaching.n_pushes=1",
          "experiment.teaching.push_duration=[3.0,4.0]"]
#: A tiny MAE (the tests' TINY_MAE): seconds to train, poor on purpose — so poor that its
#: CTRL drives the original motion some 77° from θ_ref (default arm, 2026-12-17), which the
#: physics check calls meaningless: it warns instead of stopping these plumbing runs.
TINY_MAE = ["run.physics_check=warn", "experiment.mae.data.n_scenarios=6", "experiment.mae.data.n_keyframes=2",
            "experiment.mae.data.batch_size=3", "experiment.mae.data.keyframes_per_target=1",
            "experiment.mae.data.move_keyframes=1", "experiment.mae.data.n_pushes=2",
            "experiment.mae.data.split=[0.5,0.17,0.33]",
            "experiment.mae.data.analytic_samples=256",
            "experiment.mae.network.hidden_sizes=[32,32]", "experiment.mae.network.epochs=4",
            "experiment.mae.network.batch_size=64", "experiment.mae.network.warmup_steps=2"]
#: The comparison's video of one teaching, tiny (the notebooks show it; the tests check it).
VIDEO = ["experiment.video.width=64", "experiment.video.height=48",
         "experiment.video.methods=[ALL]"]  # 3 panels: ~30 ms a frame each on 2 cores
COMPARISON = ["experiment.n_teachings=4"] + MOTION + TINY_MAE + VIDEO
#: The sweep: K × f_max, 2 × 2 points (the default force-scale axis removed), limiter on
#: (f_max acts only there), E also over the first 2 of 3 teachings.
SWEEP = (["experiment=sweep", "experiment.n_teachings=3", "experiment.teachings=[2]",
          "experiment.methods=[ALL,NONE,THETA]", "experiment.limiter=[true]",
          "~experiment.axes.experiment", "experiment.axes.controller.stiffness=[2.5e4,1e5]",
          "experiment.axes.controller.limiter.f_max=[60,100]"] + MOTION)


def run_overrides(out: str | os.PathLike) -> dict[str, list[str]]:
  """The overrides of the two runs into ``out`` (``comparison`` first: the sweep loads
  its MAE checkpoint)."""
  out = pathlib.Path(out).expanduser().resolve()
  cmp_dir = out / "comparison"
  # The sweep loads the comparison's tiny MAE, so it warns too (TINY_MAE's first entry).
  return {"comparison": COMPARISON + [f"run.dir={cmp_dir}", "run.resume=true"],
          "sweep": SWEEP + [TINY_MAE[0], f"experiment.mae.checkpoint={cmp_dir / 'checkpoint'}",
                            f"run.dir={out / 'sweep'}", "run.resume=true"]}


def cli_command() -> list[str]:
  """``mjx-musc`` of this Python (its console script, else ``python -m mjx_musc.cli``)."""
  script = pathlib.Path(sys.executable).parent / "mjx-musc"
  return [str(script)] if script.is_file() else [sys.executable, "-m", "mjx_musc.cli"]


def run_cli(overrides: Sequence[str], *, quiet: bool = False) -> None:
  """Run ``mjx-musc`` with ``overrides`` (raises ``CalledProcessError`` on failure)."""
  env = dict(os.environ)
  env.setdefault("MPLBACKEND", "Agg")
  cmd = cli_command() + list(overrides) + ["hydra/job_logging=none", "hydra/hydra_logging=none"]
  print("$", " ".join(cmd), flush=True)
  out = subprocess.run(cmd, env=env, text=True, capture_output=quiet)
  if out.returncode:
    if quiet:
      print(out.stdout[-4000:], out.stderr[-4000:], sep="\n", file=sys.stderr)
    raise subprocess.CalledProcessError(out.returncode, cmd)


def run_in_process(overrides: Sequence[str], *, quiet: bool = False) -> pathlib.Path:
  """What ``mjx-musc`` does with ``overrides``, in this process (no Hydra app): compose
  and validate the config, then the run function of its kind
  (:func:`mjx_musc.runners.registry.run_experiment`)."""
  from mjx_musc.runners.registry import load_config, run_experiment

  return run_experiment(load_config(overrides), overrides=list(overrides), verbose=not quiet)


def make_small_results(out: str | os.PathLike, *, in_process: bool = False,
                       quiet: bool = False, only: Sequence[str] | None = None
                       ) -> dict[str, pathlib.Path]:
  """Write the small comparison and sweep runs into ``out``.

  Args:
    out: the directory of both runs.
    in_process: run the experiments in this process (the tests: compiled programs are
      shared between the two runs) instead of two ``mjx-musc`` subprocesses.
    quiet: print the runs' output only when they fail (CLI) / not at all (in process).
    only: the runs to make (default both; ``["comparison"]``: the comparison alone).

  Returns:
    ``{"comparison": <out>/comparison, "sweep": <out>/sweep}`` (complete run directories;
    the runs of ``only``).
  """
  out = pathlib.Path(out).expanduser().resolve()
  paths = {}
  for name, overrides in run_overrides(out).items():
    if only is not None and name not in only:
      continue
    t0 = time.perf_counter()
    if in_process:
      run_in_process(overrides, quiet=quiet)
    else:
      run_cli(overrides, quiet=quiet)
    paths[name] = out / name
    print(f"{name}: {paths[name]} ({time.perf_counter() - t0:.1f} s)", flush=True)
  return paths


def main(argv: Sequence[str] | None = None) -> int:
  parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  parser.add_argument("out", help="directory for the runs (comparison/ and sweep/ inside)")
  parser.add_argument("--quiet", action="store_true", help="print the runs' output only "
                      "when they fail")
  parser.add_argument("--in-process", action="store_true", help="run the experiments in "
                      "this Python process instead of two mjx-musc commands")
  args = parser.parse_args(argv)
  make_small_results(args.out, in_process=args.in_process, quiet=args.quiet)
  return 0


if __name__ == "__main__":
  raise SystemExit(main())
