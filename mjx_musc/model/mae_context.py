"""The context an MAE may read beside ``(θ, f, l)`` (beyond the paper; :mod:`mjx_musc.model.mae`,
docs/design.md §4): the muscle signals' rates over the last ``k`` keyframes and each muscle's
direction memory, along recorded sequences (use) and along a data set's rows (training).

    c_t = [Δf_t, Δl_t, …, Δf_{t−k+1}, Δl_{t−k+1}],   Δx_t = x_t − x_{t−1}
    d_t,i = sign(Δl_s,i),  s = the last keyframe ≤ t with |Δl_s,i| > ε   (0 before any)

The network reads ``z_c = tanh(c / s_c)`` (:func:`context_z`; ``s_c`` fitted in
:func:`mjx_musc.model.mae.fit_normalizer`) and ``z_d = d`` (scale :data:`DIRECTION_SCALE`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from mjx_musc.model.datasets import Dataset

Array = jax.Array

#: The directions' ``s_c``: ``tanh(d / s) = d`` exactly in float32 for ``d ∈ {−1, 0, 1}``.
DIRECTION_SCALE = 1e-3


def context_z(context: Array, scale: Array) -> Array:
  """The network's input of the context: ``tanh(c / s_c)`` (``= d`` for the directions, whose
  ``s_c`` is :data:`DIRECTION_SCALE`)."""
  return jnp.tanh(jnp.asarray(context, jnp.float32) / scale)


def _last_direction(dl: Array, eps: float) -> Array:
  """``d_t`` of length changes ``dl`` ``(..., T, n)`` along axis −2 (module docstring)."""
  T = dl.shape[-2]
  last = jnp.where(jnp.abs(dl) > eps, jnp.arange(T)[:, None], -1)
  last = jax.lax.cummax(jnp.broadcast_to(last, dl.shape), axis=dl.ndim - 2)
  picked = jnp.take_along_axis(dl, jnp.maximum(last, 0), axis=-2)
  return jnp.where(last >= 0, jnp.sign(picked), 0.0)


def sequence_context(f: Array, l: Array, history: int, direction_memory: float = 0.0) -> Array:
  """The rates ``c_t`` and directions ``d_t`` (module docstring) of recorded sequences.

  Args:
    f, l: ``(..., T, n)`` tensions (N) and lengths (m) at keyframe rate.
    history: ``k``.
    direction_memory: ``ε`` (m; 0: no directions).

  Returns:
    ``(..., T, 2·n·k [+ n])``; rates before the first keyframe are 0 (at rest), directions
    0 until a muscle first moved by more than ``ε``.
  """
  f, l = jnp.asarray(f, jnp.float32), jnp.asarray(l, jnp.float32)
  pad = lambda x: jnp.concatenate([jnp.zeros_like(x[..., :1, :]), x[..., 1:, :] - x[..., :-1, :]],
                                  axis=-2)
  rate = jnp.concatenate([pad(f), pad(l)], axis=-1)  # (..., T, 2n)
  lags = []
  for j in range(int(history)):  # k is small and static
    shifted = rate if j == 0 else jnp.concatenate(
        [jnp.zeros_like(rate[..., :j, :]), rate[..., :-j, :]], axis=-2)
    lags.append(shifted)
  if direction_memory:
    lags.append(_last_direction(rate[..., f.shape[-1]:], float(direction_memory)))
  return jnp.concatenate(lags, axis=-1)


def dataset_context(ds: Dataset, history: int, direction_memory: float = 0.0) -> np.ndarray:
  """The rates ``c`` and directions ``d`` of every sample of ``ds`` ``(N, 2·n·k [+ n])``: a
  sample's predecessor is the row before it when that row is of the same scenario at the
  keyframe before (how :func:`~mjx_musc.model.datasets.collect` orders them); a sample
  without one (a scenario's first keyframe, an analytic sample) has rate 0 from there back,
  and its direction comes from the chain of predecessors alone."""
  f, l = np.asarray(ds.f, np.float64), np.asarray(ds.l, np.float64)
  n_rows = f.shape[0]
  prev = np.full(n_rows, -1)
  if n_rows > 1:
    ok = ((ds.scenario[1:] == ds.scenario[:-1]) & (ds.keyframe[1:] == ds.keyframe[:-1] + 1))
    prev[1:] = np.where(ok, np.arange(n_rows - 1), -1)
  rate = np.zeros((n_rows, 2 * f.shape[1]))
  has = prev >= 0
  rate[has] = np.concatenate([f[has] - f[prev[has]], l[has] - l[prev[has]]], axis=-1)
  out, at = [], np.arange(n_rows)
  for _ in range(int(history)):
    valid = at >= 0
    lag = np.zeros_like(rate)
    lag[valid] = rate[at[valid]]
    out.append(lag)
    at = np.where(valid, prev[np.maximum(at, 0)], -1)
  if direction_memory:
    # Chains of predecessors are runs of consecutive rows: the last move at or before a row,
    # if it is at or after the row's chain start.
    # In float32, as the sequences' (a change within rounding of ε must read alike).
    l32 = np.asarray(ds.l, np.float32)
    dl = np.zeros_like(l32)
    dl[has] = l32[has] - l32[prev[has]]
    moved = np.abs(dl) > np.float32(direction_memory)
    last = np.maximum.accumulate(np.where(moved, np.arange(n_rows)[:, None], -1), axis=0)
    start = np.maximum.accumulate(np.where(prev < 0, np.arange(n_rows), 0))[:, None]
    picked = np.take_along_axis(dl, np.maximum(last, 0), axis=0)
    out.append(np.where(last >= start, np.sign(picked), 0.0))
  if not out:
    return np.zeros((n_rows, 0), np.float32)
  return np.concatenate(out, axis=-1).astype(np.float32)
