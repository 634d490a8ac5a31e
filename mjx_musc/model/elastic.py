"""A change of the muscles' elastic elements as a length offset of each muscle's tension.

The body model's relation is ``l = h_l(θ, f)``; for the default muscle unit it is
``L(θ) − g⁻¹(f)`` (docs/design.md §4): the tendon path ``L(θ)`` minus the elastic element's
elongation at tension ``f``. When an element softens or stiffens (wear, a rupture and its
repair) only the elongation changes, one muscle at a time and as a function of that
muscle's own tension: the changed body is

    l = h_l(θ, f) + a(f),   a_i(f) = a_i(f_i)   (i = 1 … n),

with ``a_i`` the extra shortening of muscle ``i``'s measured length at tension ``f_i``
(negative when the element softens: it stretches more). The moment arms ``G = ∂h_l/∂θ``
do not change (``∂a/∂θ = 0``). :class:`ElasticCorrection` is ``a``: piecewise linear in
``f_i`` between shared tension knots, extrapolated linearly beyond the end knots; an MAE
carrying one (:attr:`mjx_musc.model.mae.MAEModel.elastic`) applies it to all three
derived functions (``h_l``, EST ``h_θ``, ``h_f``). Fitting it to data of the changed arm
is :func:`fit_elastic_correction` on any body model's ``h_l`` residual
(:func:`mjx_musc.model.mae_training.fit_elastic_correction` for an MAE).

Symbols: ``a`` (:attr:`ElasticCorrection.offsets` at :attr:`ElasticCorrection.knots`),
``f`` tensions in N, ``l`` lengths in m.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_musc.errors import ConfigError

Array = jax.Array


@struct.dataclass
class ElasticCorrection:
  """``a(f)``: per-muscle length offsets, piecewise linear in the muscle's tension (a pytree).

  Attributes:
    knots: ``(K,)`` increasing tensions, N, shared by every muscle (``K ≥ 2``).
    offsets: ``(n, K)`` ``a_i`` at the knots, m.
  """

  knots: Array
  offsets: Array

  def __call__(self, f: Array) -> Array:
    """``a(f)``: ``(..., n)`` tensions → ``(..., n)`` length offsets, m."""
    k = jnp.asarray(self.knots, jnp.float32)
    o = jnp.asarray(self.offsets, jnp.float32)
    f = jnp.asarray(f, jnp.float32)
    idx = jnp.clip(jnp.searchsorted(k, f, side="right") - 1, 0, k.shape[0] - 2)
    k0, k1 = k[idx], k[idx + 1]
    w = (f - k0) / (k1 - k0)  # outside [0, 1] beyond the end knots: linear extrapolation
    muscle = jnp.arange(o.shape[0])
    o0, o1 = o[muscle, idx], o[muscle, idx + 1]
    return o0 + w * (o1 - o0)

  @property
  def n_knots(self) -> int:
    return int(np.shape(self.knots)[0])


def hat_basis(f: np.ndarray, knots: np.ndarray) -> np.ndarray:
  """``(N,)`` tensions → ``(N, K)`` weights of the knots in :meth:`ElasticCorrection.__call__`
  (rows sum to 1; beyond the end knots the two end weights extrapolate)."""
  k = np.asarray(knots, np.float64)
  f = np.asarray(f, np.float64)
  idx = np.clip(np.searchsorted(k, f, side="right") - 1, 0, k.size - 2)
  w = (f - k[idx]) / (k[idx + 1] - k[idx])
  basis = np.zeros((f.size, k.size))
  rows = np.arange(f.size)
  basis[rows, idx] = 1.0 - w
  basis[rows, idx + 1] = w
  return basis


def fit_elastic_correction(f: np.ndarray, residual: np.ndarray, *, knot_spacing: float = 10.0,
                           f_max: float | None = None, smoothness: float = 1e-2,
                           ridge: float = 1e-4) -> tuple[ElasticCorrection, dict[str, Any]]:
  """``a(f)`` that best explains samples of the changed arm on top of a body model's ``h_l``.

  Per muscle ``i``, with the residual ``r = l − h_l(θ, f)`` of the ``N`` samples (lengths in
  mm inside the solve, so the weights read on a millimetre scale), ``a_i`` at the knots is

      argmin_w  (1/N) Σ_s (r_si − B(f_si)·w)² + smoothness · ‖D₂ w‖² + ridge · ‖w‖²,

  ``B`` the piecewise-linear hat basis (:func:`hat_basis`), ``D₂`` second differences across
  knots (where the data hold no tension the correction continues the neighbouring slope),
  solved in closed form (``K × K`` per muscle). Knots every ``knot_spacing`` N from 0 to
  ``f_max`` (default: the largest tension of the samples); a fixed ``f_max`` (e.g. the
  motors' tension limit) gives every fit the same ``K``, hence one compiled program for
  every corrected model.

  Args:
    f: ``(N, n)`` tensions (what the load cells read), N.
    residual: ``(N, n)`` ``l − h_l(θ, f)`` of the body model being corrected, m.
    knot_spacing: N between knots.
    f_max: the last knot, N.
    smoothness: weight of the second differences (mm², per the formula).
    ridge: weight of ``‖w‖²`` (keeps knots with neither data nor neighbours at 0).

  Returns:
    ``(a, info)``: ``info`` has ``knots`` (N), ``offsets_mm`` ``(n, K)`` and per muscle
    ``residual_rms_before_mm`` / ``residual_rms_after_mm`` on the samples.

  Raises:
    ConfigError: no samples, mismatched shapes, non-positive ``knot_spacing``, negative
      weights.
  """
  f = np.asarray(f, np.float64)
  r_mm = 1e3 * np.asarray(residual, np.float64)
  if f.ndim != 2 or len(f) == 0 or r_mm.shape != f.shape:
    raise ConfigError(f"fit_elastic_correction: no samples or mismatched shapes (f "
                      f"{f.shape}, residual {r_mm.shape})")
  if not knot_spacing > 0:
    raise ConfigError(f"fit_elastic_correction: knot_spacing must be > 0, got {knot_spacing}")
  if smoothness < 0 or ridge < 0:
    raise ConfigError(f"fit_elastic_correction: smoothness and ridge must be >= 0, got "
                      f"{smoothness}, {ridge}")
  top = max(float(np.max(f)) if f_max is None else float(f_max), knot_spacing)
  knots = np.arange(0.0, top + 0.5 * knot_spacing, knot_spacing)
  if knots[-1] < top:
    knots = np.append(knots, knots[-1] + knot_spacing)
  k = knots.size
  d2 = np.diff(np.eye(k), 2, axis=0)
  reg = smoothness * d2.T @ d2 + ridge * np.eye(k)
  offsets_mm = np.zeros((f.shape[1], k))
  after_mm = np.empty_like(r_mm)
  for i in range(f.shape[1]):
    b = hat_basis(f[:, i], knots)
    offsets_mm[i] = np.linalg.solve(b.T @ b / len(f) + reg, b.T @ r_mm[:, i] / len(f))
    after_mm[:, i] = r_mm[:, i] - b @ offsets_mm[i]
  a = ElasticCorrection(knots=jnp.asarray(knots, jnp.float32),
                        offsets=jnp.asarray(1e-3 * offsets_mm, jnp.float32))
  info = {"knots": knots.tolist(), "offsets_mm": offsets_mm.tolist(),
          "residual_rms_before_mm": np.sqrt(np.mean(r_mm ** 2, axis=0)).tolist(),
          "residual_rms_after_mm": np.sqrt(np.mean(after_mm ** 2, axis=0)).tolist()}
  return a, info
