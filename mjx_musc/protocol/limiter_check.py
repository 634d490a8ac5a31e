"""The limiter against the body (issue 35 item 1): does the unpushed original motion
itself engage the tension limiter (eq. 3), so that a limiter-on teaching would measure the
limiter against the body rather than the teaching?

Two signs, either enough: CTRL's tensions ``f_ref`` above ``f_max`` before any rollout,
and the original's measured limiter state ``Δl_e,orig`` above :data:`LIMITER_ENGAGED_M`
after it. The suggestion is a limiter that would not engage: 1.2 × the largest ``f_ref``,
rounded up to 10 N.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


#: The limiter state of the unpushed original above which the limiter counts as engaged by
#: the motion itself (m): C_minus relaxes Δl_e at 1e-3 mm/N, so a limiter that only
#: brushes f_max stays far below this.
LIMITER_ENGAGED_M = 1e-3


def limiter_engagement(f_ref: np.ndarray, f_max: np.ndarray,
                       delta_l_e_orig: np.ndarray | None = None,
                       muscle_names: Sequence[str] | None = None) -> dict[str, Any]:
  """Does the original motion itself engage the tension limiter (paper eq. 3)?

  With ``f_ref > f_max`` the limiter relaxes the muscles where nobody pushes, so every
  limiter-on result measures the limiter against the body rather than a teaching (a
  body whose CTRL tensions exceed the comparison's 100 N, e.g. a human-arm MJCF of
  400–1 000 N muscles).

  Args:
    f_ref: ``(T, n)`` CTRL's tensions of the original motion, N.
    f_max: ``(n,)`` or ``(P, n)`` the limiter's threshold, N.
    delta_l_e_orig: the unpushed original's measured limiter state ``Δl_e``, ``(..., T, n)``
      m (limiter on), or ``None`` before any rollout.

  Returns:
    ``{engaged, f_ref_max_n, f_ref_max_muscle, f_max_n, delta_l_e_orig_max_mm,
    suggested_f_max_n}``: ``engaged`` where ``max f_ref > f_max`` or
    ``max Δl_e,orig >`` :data:`LIMITER_ENGAGED_M`; the suggestion is 1.2 × the largest
    ``f_ref``, rounded up to 10 N.
  """
  f_ref = np.asarray(f_ref, np.float64)
  f_max = np.atleast_2d(np.asarray(f_max, np.float64))  # (P, n)
  peak = f_ref.max(axis=0)  # (n,)
  worst = int(np.argmax(peak - f_max.min(axis=0)))
  over = bool((peak[None] > f_max).any())
  out = {"f_ref_max_n": float(peak.max()),
         "f_ref_max_muscle": muscle_names[int(np.argmax(peak))] if muscle_names else
         int(np.argmax(peak)),
         "f_max_n": float(f_max[:, worst].min()),
         "suggested_f_max_n": float(10.0 * np.ceil(1.2 * peak.max() / 10.0)),
         "f_ref_over_f_max": over}
  engaged = over
  if delta_l_e_orig is not None:
    dle = float(np.nanmax(np.asarray(delta_l_e_orig))) if np.size(delta_l_e_orig) else 0.0
    out["delta_l_e_orig_max_mm"] = dle * 1e3
    engaged = engaged or dle > LIMITER_ENGAGED_M
  out["engaged"] = bool(engaged)
  return out


def limiter_engagement_message(report: Mapping[str, Any], *, going_on: bool = False) -> str:
  """One line naming ``controller.limiter.f_max`` and a value that would not engage
  (``going_on``: the run goes on, ``run.physics_check=warn``)."""
  why = (f"CTRL needs up to {report['f_ref_max_n']:.0f} N ({report['f_ref_max_muscle']}) to "
         f"follow the original motion, above f_max = {report['f_max_n']:g} N"
         if report["f_ref_over_f_max"] else
         f"the unpushed original's limiter state reaches "
         f"{report.get('delta_l_e_orig_max_mm', float('nan')):.1f} mm (> "
         f"{LIMITER_ENGAGED_M * 1e3:g} mm)")
  return (f"controller.limiter.f_max: the limiter engages without a push ({why}), so every "
          "limiter-on result would measure the limiter against the body, not a teaching; set "
          f"controller.limiter.f_max={report['suggested_f_max_n']:g} (1.2 × the largest f_ref) "
          "or more" + ("; run.physics_check=warn: going on, every limiter-on row marked"
                       if going_on else
                       ", or run.physics_check=warn to go on with the limiter-on rows marked"))
