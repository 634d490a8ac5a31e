"""The simulation demo: ``python experiments/demo.py [hydra overrides]``
(= ``mjx-musc experiment=demo ...``).

The work is in :func:`mjx_musc.runners.demo.run_demo`; this file only hands the command line to
the ``mjx-musc`` entry point (Hydra composes ``configs/``).
"""

import sys

from mjx_musc.cli import main

if __name__ == "__main__":
  if not any(a.startswith("experiment=") for a in sys.argv[1:]):
    sys.argv.insert(1, "experiment=demo")
  main()
