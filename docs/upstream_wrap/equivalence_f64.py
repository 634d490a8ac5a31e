"""The robust wrap (mjx_musc.sim.wrap.wrap_circle) is MJX's wrap_circle in float64.

Run from the project root: ``python docs/upstream_wrap/equivalence_f64.py [N]``. Draws N
random 2-D configurations (both sites at 1.0001–6 r from the centre, any direction, a
random sidesite) and compares arc length and tangent points of the two functions in
float64, with and without a sidesite, in one jit(vmap) call each.
"""
import sys

import jax
import jax.numpy as jnp
import numpy as np

jax.config.update("jax_enable_x64", True)

from mjx_musc.sim import wrap  # noqa: E402

N = int(sys.argv[1]) if len(sys.argv) > 1 else 400_000
r = 0.03
rng = np.random.default_rng(0)


def ring(n, lo, hi):
  rad, ang = rng.uniform(lo, hi, n), rng.uniform(-np.pi, np.pi, n)
  return np.stack([rad * np.cos(ang), rad * np.sin(ang)], 1)


D = np.concatenate([ring(N, 1.0001 * r, 6 * r), ring(N, 1.0001 * r, 6 * r)], 1)
SD = ring(N, 1, 1) * r
for has in (True, False):
  call = lambda f: jax.jit(jax.vmap(lambda d, sd: f(d, sd, jnp.array([has]), jnp.array(r))))  # noqa: E731
  wu, pu = call(wrap.UPSTREAM_WRAP_CIRCLE)(D, SD)
  wr, pr = call(wrap.wrap_circle)(D, SD)
  dw = np.abs(np.asarray(wu) - np.asarray(wr)).ravel()
  dp = np.abs(np.asarray(pu) - np.asarray(pr)).max(1)
  print(f"sidesite {has!s:>5}: {N} cases, {np.mean(np.asarray(wu) > 0):.1%} wrap; "
        f"max |Δ arc length| {dw.max():.2e} m, max |Δ tangent point| {dp.max():.2e} m; "
        f"cases > 1e-9 m: {int(((dw > 1e-9) | (dp > 1e-9)).sum())}")
