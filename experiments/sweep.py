"""A parameter sweep of the comparison: every point of a grid of traced parameters in one program.

  python experiments/sweep.py [overrides]         # = mjx-musc experiment=sweep [overrides]

``E`` per point × number of teachings × limiter × method in one tidy ``sweep.csv`` and
``E_vs_<axis>.png`` (:func:`mjx_musc.runners.sweep.run_sweep`). E.g.
``experiment.axes.controller.stiffness=[2.5e4,1e5] experiment.n_teachings=8``.

The overrides are Hydra's (``key=value``, ``group=option``); the config is
``configs/experiment/sweep.yaml`` composed with the rest of ``configs/``. A bad key or
value ends with one line naming it and exit status 2, before anything is written; a
non-finite rollout or a failed physics check with exit status 3. Multirun sweeps (``-m``)
and Slurm go through ``mjx-musc``.
"""

import sys

from mjx_musc import cli, runtime


def main(argv: list[str]) -> None:
  """Compose and validate the config, then run the experiment (it prints its stages and
  its run directory)."""
  runtime.configure()  # full-precision float32 matmuls: set before anything computes
  from mjx_musc.runners.registry import load_config
  from mjx_musc.runners.sweep import run_sweep

  with cli.exit_on_run_error():
    cfg = load_config(["experiment=sweep", *argv])
    run_sweep(cfg, overrides=argv)


if __name__ == "__main__":
  main(sys.argv[1:])
