"""The comparison experiment (paper §IV-B), the main job: every method over many teachings.

  python experiments/comparison.py [overrides]         # = mjx-musc [overrides]

Trains (or loads: ``experiment.mae.checkpoint=<run>/checkpoint``) the robot's MAE, plays
the original motion, lets the simulated human push the arm in ``experiment.n_teachings``
teachings (limiter off and on), reproduces each with every method and writes the ``E``
table with 95 % CIs, paired differences and figures
(:func:`mjx_musc.runners.comparison.run_comparison`). E.g.
``experiment.n_teachings=64 realism=off``.

The overrides are Hydra's (``key=value``, ``group=option``); the config is
``configs/experiment/comparison.yaml`` composed with the rest of ``configs/``. A bad key or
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
  from mjx_musc.runners.comparison import run_comparison

  with cli.exit_on_run_error():
    cfg = load_config(["experiment=comparison", *argv])
    run_comparison(cfg, overrides=argv)


if __name__ == "__main__":
  main(sys.argv[1:])
