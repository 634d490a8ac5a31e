"""The task experiments: box wiping (paper §IV-C) and drawing (§IV-D).

  python experiments/tasks.py [overrides]         # = mjx-musc experiment=wiping [overrides]

An IK plan on the object's nominal pose, random variations of the scene, teaching by an
impedance hand, every method's reproduction; contact, force, path and trace metrics with
CIs, figures and a rendered sequence (:func:`mjx_musc.runners.tasks.run_task`). Drawing:
``python experiments/tasks.py experiment=drawing`` (a later ``experiment=`` wins).

The overrides are Hydra's (``key=value``, ``group=option``); the config is
``configs/experiment/wiping.yaml`` composed with the rest of ``configs/``. A bad key or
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
  from mjx_musc.runners.tasks import run_task

  with cli.exit_on_run_error():
    cfg = load_config(["experiment=wiping", *argv])
    run_task(cfg, overrides=argv)


if __name__ == "__main__":
  main(sys.argv[1:])
