"""Evaluating a batched jitted function in fixed-size chunks.

Per-posture work (commands, lengths) runs through one compiled program of a fixed batch
size, whatever the caller's batch: no recompilation when the number of postures changes
(a test with 3, a sweep with 65 536), bounded memory, and a single entry in the
persistent compilation cache.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

#: Rows per call of the chunked per-posture programs.
CHUNK = 256


def uncommitted(tree: Any) -> Any:
  """``tree``'s concrete arrays as host NumPy arrays (tracers unchanged).

  A jitted program is lowered anew when an argument that was placed on the device by the
  host (uncommitted) comes next as the output of another program (committed to its
  device): the same function then compiles twice. Entry points whose inputs come from both
  (CTRL's targets: a motion from the host, ``θ_est`` from the device) pass them through
  this first, so they are always uncommitted.
  """
  return jax.tree.map(lambda x: x if isinstance(x, jax.core.Tracer) else np.asarray(x), tree)


def map_chunks(fn: Callable[..., Any], *batched: Any, chunk: int = CHUNK, host: bool = False
               ) -> Any:
  """``fn(*batched)`` computed ``chunk`` rows at a time (leading axis of every leaf).

  The last chunk is padded by repeating its final row (valid input, so no NaN) and the
  padding is dropped from the result.

  Args:
    fn: a (jitted) function of batched pytrees returning a batched pytree.
    *batched: pytrees whose leaves share the leading axis ``B``.
    chunk: rows per call.
    host: gather each chunk's output to host NumPy arrays as it comes (large outputs
      never sit on the device all at once).

  Returns:
    ``fn``'s output for all ``B`` rows (JAX arrays; NumPy arrays with ``host``).
  """
  leaves = jax.tree.leaves(batched)
  if not leaves:
    raise ValueError("map_chunks: no batched inputs")
  n = int(np.shape(leaves[0])[0])
  if n == 0:
    raise ValueError("map_chunks: empty batch")
  n_pad = -(-n // chunk) * chunk
  idx = np.minimum(np.arange(n_pad), n - 1)
  outs = []
  for start in range(0, n_pad, chunk):
    rows = idx[start:start + chunk]
    out = fn(*jax.tree.map(lambda x: jnp.asarray(x)[rows], batched))
    outs.append(jax.tree.map(np.asarray, jax.device_get(out)) if host else out)
  cat = np.concatenate if host else jnp.concatenate
  return jax.tree.map(lambda *xs: cat(xs)[:n], *outs)
