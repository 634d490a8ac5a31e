"""The simulation demo: random reachable postures held under random smooth pushes.

  python experiments/demo.py [overrides]         # = mjx-musc experiment=demo [overrides]

One batch of ``experiment.n_scenarios`` scenarios, compiled and run once; the run
directory holds the recording, the per-scenario metrics (``summary.csv``) and figures
(:func:`mjx_musc.runners.demo.run_demo`). E.g. ``experiment.n_scenarios=64 body=arm_box``.

The overrides are Hydra's (``key=value``, ``group=option``); the config is
``configs/experiment/demo.yaml`` composed with the rest of ``configs/``. A bad key or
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
  from mjx_musc.runners.demo import run_demo

  with cli.exit_on_run_error():
    cfg = load_config(["experiment=demo", *argv])
    run_demo(cfg, overrides=argv)


if __name__ == "__main__":
  main(sys.argv[1:])
