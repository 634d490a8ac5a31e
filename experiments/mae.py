"""The MAE experiment: collect data, train the Musculoskeletal AutoEncoder, check EST and CTRL.

  python experiments/mae.py [overrides]         # = mjx-musc experiment=mae [overrides]

Data from batched rollouts, training, EST / ``h_l`` / ``h_f`` on held-out rollouts, CTRL in
closed loop and the online update after elastic degradation; the trained MAE is the run's
``checkpoint/`` (:func:`mjx_musc.runners.mae.run_mae`). E.g.
``experiment.network.epochs=150``.

The overrides are Hydra's (``key=value``, ``group=option``); the config is
``configs/experiment/mae.yaml`` composed with the rest of ``configs/``. A bad key or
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
  from mjx_musc.runners.mae import run_mae

  with cli.exit_on_run_error():
    cfg = load_config(["experiment=mae", *argv])
    run_mae(cfg, overrides=argv)


if __name__ == "__main__":
  main(sys.argv[1:])
