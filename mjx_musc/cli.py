"""``mjx-musc``: the command line (Hydra) entry point.

``mjx-musc`` runs the default experiment (the paper's comparison of compensation
methods, :func:`mjx_musc.runners.comparison.run_comparison`) with ``configs/config.yaml``;
``experiment=<option>`` picks another experiment (its ``kind`` selects the schema, the
validator and the run function: :data:`mjx_musc.runners.registry.EXPERIMENTS`), and Hydra
overrides change any key or config group::

  mjx-musc experiment.n_teachings=4096 experiment.batch_size=16384   # on a GPU
  mjx-musc experiment.mae.checkpoint=runs/comparison/<stamp>/checkpoint realism=off
  mjx-musc experiment=mae               # collect data, train the MAE, EST/CTRL metrics
  mjx-musc experiment=demo experiment.n_scenarios=4 body=arm_box   # the simulation demo
  mjx-musc run.dir=runs/try1            # a chosen run directory (never a completed one)
  mjx-musc --cfg job                    # print the composed config and exit
  mjx-musc -m experiment.seed=0,1,2     # Hydra multirun: one run directory per job
  mjx-musc --config-dir my_configs body=my_robot   # your own group options

Sweeps (``-m``): job ``n`` writes to ``<hydra.sweep.dir>/<n>`` (its ``run.dir``, unless
given; ``hydra.sweep.dir`` defaults to ``<run.root>/multirun/<timestamp>``). Resume an
interrupted sweep by rerunning the same command with its explicit ``hydra.sweep.dir`` and
``run.resume=true``: completed jobs are skipped, partial ones rerun, and a job whose
directory holds a different run (a changed command) stops with a config error::

  mjx-musc -m experiment.seed=0,1,2 hydra.sweep.dir=runs/multirun/s1
  mjx-musc -m experiment.seed=0,1,2 hydra.sweep.dir=runs/multirun/s1 run.resume=true
  mjx-musc -m hydra/launcher=slurm hydra.launcher.partition=gpu experiment.seed=0,1,2 \
      hydra.sweep.dir=runs/multirun/s1        # Slurm jobs (hydra-submitit-launcher)

Bad configs end with a one-paragraph message naming the key and exit status 2 (Hydra's
own composition errors, e.g. an unknown config-group option, exit with 1); a non-finite
rollout, or a body that fails the physics check (:mod:`mjx_musc.report.sanity`), exits
with 3 (such a job also ends a local ``-m`` sweep). Hydra writes nothing into the working
directory: outputs go to the run directory (a sweep's ``multirun.yaml`` to
``hydra.sweep.dir``; submitit's logs to ``hydra.sweep.dir/.submitit``).

This module is the entry point of the console scripts ``mjx-musc`` (:func:`main`) and
``mjx-musc-collect`` (:func:`collect_main`): it sets the process-wide settings
(:func:`mjx_musc.runtime.configure`: float32 matmuls at full precision unless
``MJX_MUSC_MATMUL_PRECISION`` says otherwise, ``mujoco.mjx`` imported without its
MJX-Warp lines) before it imports any runner, and stays thin: the experiments are in the
registry (:mod:`mjx_musc.runners.registry`).
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator, Sequence

import hydra
from omegaconf import DictConfig

from mjx_musc import runtime
from mjx_musc.errors import ConfigError, NonFiniteRolloutError, PhysicsSanityError


def _report(kind: str, e: BaseException, status: int) -> None:
  notes = "".join(f"\n  {n}" for n in getattr(e, "__notes__", []))
  print(f"mjx-musc: {kind}: {e}{notes}", file=sys.stderr, flush=True)
  raise SystemExit(status)


@contextlib.contextmanager
def exit_on_run_error() -> Iterator[None]:
  """The command line's ending of a run that fails: one paragraph on stderr and exit
  status 2 for a config error, 3 for a non-finite rollout or a failed physics check
  (used by ``mjx-musc`` and ``experiments/*.py``)."""
  try:
    yield
  except ConfigError as e:
    _report("config error", e, 2)
  except NonFiniteRolloutError as e:
    _report("simulation failed", e, 3)
  except PhysicsSanityError as e:
    _report("physics check failed", e, 3)


def _app(cfg: DictConfig) -> None:
  """Hydra's task function: one run (one job of a ``-m`` sweep, perhaps in a process of its
  own, hence :func:`mjx_musc.runtime.configure` here too)."""
  runtime.configure()
  from hydra.core.hydra_config import HydraConfig
  from hydra.types import RunMode

  from mjx_musc.runners.registry import run_experiment

  hc = HydraConfig.get()
  if hc.mode == RunMode.MULTIRUN and cfg.run.dir is None:
    # The job's own directory: rerunning the same sweep (run.resume=true) finds it again.
    cfg.run.dir = os.path.join(hc.sweep.dir, hc.sweep.subdir)
  with exit_on_run_error():
    run_experiment(cfg, overrides=list(hc.overrides.task))


def main() -> None:
  """Console script ``mjx-musc``: Hydra composes ``configs/`` and runs the experiment."""
  runtime.configure()  # before any runner (hence mujoco.mjx) is imported
  from mjx_musc.runners.registry import CONFIG_DIR, check_override_keys

  with exit_on_run_error():
    check_override_keys(sys.argv[1:])  # unknown keys, with a suggestion, before Hydra
  hydra.main(version_base="1.3", config_path=str(CONFIG_DIR), config_name="config")(_app)()


def collect_main(argv: Sequence[str] | None = None) -> int:
  """Console script ``mjx-musc-collect SWEEP_DIR``
  (:func:`mjx_musc.runners.sweep.collect_main`)."""
  runtime.configure()
  from mjx_musc.runners.sweep import collect_main as collect

  return collect(argv)


if __name__ == "__main__":
  main()
