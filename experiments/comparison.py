"""The comparison experiment (the main job): ``python experiments/comparison.py [overrides]``
(= ``mjx-musc ...``).

The work is in :func:`mjx_musc.runners.comparison.run_comparison`; this file only hands the
command line to the ``mjx-musc`` entry point (Hydra composes ``configs/``).
"""

from mjx_musc.cli import main

if __name__ == "__main__":
  main()
