"""mjx_musc.sim: the simulated body, its muscle units and low-level control, rollouts.

Importing this package replaces MJX's tendon-wrap decision function with the project's
numerically robust one (:mod:`mjx_musc.sim.wrap`): in float32, MJX 3.17's sphere and
cylinder wrapping flips to the far side of the geom near grazing postures, so MJX's
tendon lengths jumped by tens of mm where C MuJoCo's do not. It is the only process-wide
change the package makes on import (docs/design.md §7.1): without it no MJX result of the
project agrees with C MuJoCo.
"""

from mjx_musc.sim import wrap as _wrap

_wrap.install()
