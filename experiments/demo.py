"""The simulation demo: ``python experiments/demo.py [hydra overrides]`` (same as ``mjx-musc``).

The work is in :func:`mjx_musc.demo.run_demo`; this file only hands the command line to
the ``mjx-musc`` entry point (Hydra composes ``configs/``).
"""

from mjx_musc.cli import main

if __name__ == "__main__":
  main()
