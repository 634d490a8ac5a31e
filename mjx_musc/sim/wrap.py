"""A numerically robust tendon wrap for MJX: C MuJoCo's geometry, decided by angles.

**The flaw** (``mujoco-mjx`` 3.17.0, ``mujoco/mjx/_src/support.py``, ``wrap_circle``; C
MuJoCo's ``wrap_circle`` in ``engine_util_misc.c`` has the same formulas). A spatial
tendon ``site₀ → geom → site₁`` wraps a sphere or cylinder of radius ``r`` in a 2-D frame
where the sites are ``d₀, d₁``. Each winding ``s = ±1`` has two tangent points
``sol_s = (t₀, t₁)``; the winding is rejected (goodness −10000) when the tangent segments
``d₀–t₀`` and ``d₁–t₁`` cross, tested by ``_is_intersect``: the two lines' intersection
parameters ``a = num_a / det`` and ``b = num_b / det``, each a difference of products of
coordinate differences, and ``0 ≤ a, b ≤ 1``. Where the straight segment ``d₀–d₁`` grazes
the circle (the short arc ``→ 0``), the two tangent segments are nearly collinear and meet
near the tangent points: ``det`` is a difference of near-equal numbers and ``a − 1`` is of
the order of the arc over the segment's length. In float32 its rounding error is larger
than that margin, so the *correct* short winding is flagged as crossing and the other
winding — around the far side of the geom — is taken: the tendon jumps by tens of mm
(``deltoid_ant`` of the default arm: 267.2 mm in MJX against 174.7 mm in C, the far side
of the 45 mm shoulder sphere). Which postures flip depends on how XLA rounds (batch size,
device): a posture right at batch 1 can be wrong at batch 1 024 and on a GPU. The same
test runs once more on the chosen winding (``intersect`` → no wrap), and the arc length
``_length_circle`` decides between ``angle`` and ``2π − angle`` by the sign of
``t₀ × t₁``, again a difference of near-equal numbers at a short arc. C does the same in
float64, where the margin is ~10⁹ times the rounding.

**The fix**: the same model (C's tangent points, sidesite rule and goodness), with the
three ill-conditioned decisions made from angles that are well conditioned in float32.
With ``ψ = atan2(d₀ × d₁, d₀·d₁)`` the signed angle from site 0 to site 1 seen from the
centre and ``α_i = atan2(√(|d_i|² − r²), r)`` (the angle between ``d_i`` and its tangent
point, ``arccos(r/|d_i|)``), winding ``s`` has the signed arc

    raw_s = −s·ψ − α₀ − α₁,        arc_s = raw_s mod 2π   (C's ``length_circle``);

the winding with ``−s·ψ > 0`` goes round the near side (``arc < π``), the other round the
far side. The near winding's tangent segments cross exactly when ``raw_s < 0`` — the
straight segment then misses the circle — and the far winding's never do. So:

* ``crossing_s = near_s ∧ raw_s < 0`` replaces both ``_is_intersect`` calls;
* the straight segment misses the circle when the near winding's ``raw ≤ 0``: the same
  quantity, so "no wrap" and "wrap with a short arc" meet continuously (``arc → 0``)
  instead of being decided by two different roundings;
* ``arc_s`` is ``raw_s`` or ``raw_s + 2π`` by that same split, never by a cross product's
  sign.

Every other case (a site inside the geom, a degenerate circle or segment, the sidesite's
side ``sd·seg ≥ 0``, the goodness ``sd·mid(t₀, t₁)`` or ``−|t₀ − t₁|²`` and C's tie rule
``good₀ > good₁ ? 0 : 1``) is C's. Those are discontinuities of MuJoCo's model itself — a
sidesite exactly perpendicular to the segment, two windings of equal goodness — where C
jumps too; only the rounding moves them, by ~10⁻⁷ rad.

:func:`install` puts :func:`wrap_circle` in place of MJX's (``support.wrap_circle``, which
``support.wrap`` calls, which ``smooth.tendon`` — inside ``mjx.tendon`` and
``mjx.fwd_position`` — vmaps over a model's wrapped segments). :mod:`mjx_musc.sim` calls
it on import, so every program it traces afterwards uses the robust wrap; a program traced
before keeps what it was traced with. The replacement is checked against the function it
replaces (:data:`AUDITED_SOURCE_SHA256`): another MJX version fails loudly rather than
being patched blind. :func:`upstream` is a context manager for tracing with MJX's own
function (the reproduction test and ``docs/upstream_wrap/report.py``). Inside-wrapping
(``is_wrap_inside``, ``wrap_inside``) is left as it is: none of the project's models use it.

Differentiable: ``atan2`` and ``sqrt`` of positive arguments, selections by ``where``.
"""

from __future__ import annotations

import contextlib
import hashlib
import inspect
from collections.abc import Iterator

import jax
import jax.numpy as jnp
import mujoco
from mujoco.mjx._src import math as mjx_math
from mujoco.mjx._src import support as mjx_support

Array = jax.Array

#: The ``mujoco-mjx`` version whose ``wrap_circle`` was audited and is replaced.
AUDITED_MJX_VERSION = "3.17.0"
#: sha256 of ``inspect.getsource(support.wrap_circle)`` of that version.
AUDITED_SOURCE_SHA256 = "1969a8ad25a0ca80bb52f9ef3a8ecc8a00e067b80c9f2b68860a424c38a1b71e"

#: MJX's own ``wrap_circle`` (kept before :func:`install` replaces it).
UPSTREAM_WRAP_CIRCLE = mjx_support.wrap_circle


def _source_sha256(fn) -> str:
  return hashlib.sha256(inspect.getsource(fn).encode()).hexdigest()


def wrap_circle(d: Array, sd: Array, sidesite: Array, rad: Array) -> tuple[Array, Array]:
  """Arc length and tangent points of a tendon wrapped outside a circle (2-D).

  Same contract as MJX's ``support.wrap_circle`` and C MuJoCo's ``wrap_circle``, with the
  crossing tests and the arc's side decided by the angles of the module docstring.

  Args:
    d: ``(4,)`` the two sites in the circle's frame, ``(d₀ₓ, d₀ᵧ, d₁ₓ, d₁ᵧ)``, m.
    sd: ``(2,)`` the sidesite's direction scaled to ``rad`` (ignored without a sidesite).
    sidesite: ``()`` or ``(1,)`` bool, whether the wrap has a sidesite.
    rad: ``()`` the circle's radius ``r``, m.

  Returns:
    ``(wlen, pnt)``: the arc length ``r·arc`` (−1 where the tendon does not wrap) and the
    ``(4,)`` tangent points ``(t₀ₓ, t₀ᵧ, t₁ₓ, t₁ᵧ)`` (zeros where it does not).
  """
  minval = mujoco.mjMINVAL
  p0, p1 = d[:2], d[2:]
  sqlen0 = p0[0] ** 2 + p0[1] ** 2
  sqlen1 = p1[0] ** 2 + p1[1] ** 2
  sqrad = rad * rad
  dif = p1 - p0
  dd = dif[0] ** 2 + dif[1] ** 2
  a = jnp.clip(-(dif[0] * p0[0] + dif[1] * p0[1]) / jnp.maximum(minval, dd), 0, 1)
  seg = p0 + a * dif  # the point of the straight segment nearest the centre

  sqrt0 = jnp.sqrt(jnp.maximum(minval, sqlen0 - sqrad))
  sqrt1 = jnp.sqrt(jnp.maximum(minval, sqlen1 - sqrad))
  alpha0, alpha1 = jnp.arctan2(sqrt0, rad), jnp.arctan2(sqrt1, rad)
  psi = jnp.arctan2(p0[0] * p1[1] - p0[1] * p1[0], p0[0] * p1[0] + p0[1] * p1[1])

  sgn = jnp.array([1.0, -1.0], dtype=d.dtype)
  raw = -sgn * psi - (alpha0 + alpha1)  # (2,) signed arc of each winding, in (−2π, π)
  arc = jnp.where(raw < 0, raw + 2 * jnp.pi, raw)
  crossing = (raw < 0) & (raw >= -2 * jnp.minimum(alpha0, alpha1))
  misses = jnp.max(raw) <= 0  # the straight segment misses the circle: |ψ| ≤ α₀ + α₁

  # C's tangent points of each winding (well conditioned away from |d_i| = r).
  def _sol(s):
    t00 = (p0[0] * sqrad + s * rad * p0[1] * sqrt0) / jnp.maximum(minval, sqlen0)
    t01 = (p0[1] * sqrad - s * rad * p0[0] * sqrt0) / jnp.maximum(minval, sqlen0)
    t10 = (p1[0] * sqrad - s * rad * p1[1] * sqrt1) / jnp.maximum(minval, sqlen1)
    t11 = (p1[1] * sqrad + s * rad * p1[0] * sqrt1) / jnp.maximum(minval, sqlen1)
    return jnp.array([[t00, t01], [t10, t11]])

  sol = jax.vmap(_sol)(sgn)  # (2 windings, 2 points, 2)
  has_side = jnp.reshape(sidesite, ()).astype(bool)
  mid = jax.vmap(lambda s: mjx_math.normalize(s[0] + s[1]).reshape(-1))(sol)
  chord = sol[:, 0] - sol[:, 1]
  good = jnp.where(has_side, mid @ sd, -jnp.sum(chord * chord, axis=-1))
  good = jnp.where(crossing, -10000.0, good)
  i = jnp.where(good[0] > good[1], 0, 1)  # C's tie rule

  side_ok = jnp.where(has_side, jnp.dot(sd, seg) >= 0, True)
  invalid = ((sqlen0 < sqrad) | (sqlen1 < sqrad) | (rad < minval) | (dd < minval)
             | (misses & side_ok) | crossing[i])
  # MJX passes ``sidesite`` as (1,) and expects ``wlen`` of that shape.
  wlen = jnp.reshape(jnp.where(invalid, -1.0, rad * arc[i]), jnp.shape(sidesite))
  pnt = jnp.where(invalid, jnp.zeros(4, d.dtype), sol[i].reshape(-1))
  return wlen, pnt


def is_installed() -> bool:
  """Whether MJX's ``support.wrap_circle`` is this module's :func:`wrap_circle`."""
  return mjx_support.wrap_circle is wrap_circle


def install() -> None:
  """Put :func:`wrap_circle` in place of MJX's (idempotent).

  Raises:
    RuntimeError: the installed ``mujoco-mjx`` is not the audited version, or its
      ``wrap_circle`` is not the audited source: re-audit before patching another MJX.
  """
  if is_installed():
    return
  from importlib.metadata import version
  have = version("mujoco-mjx")
  digest = _source_sha256(UPSTREAM_WRAP_CIRCLE)
  if have != AUDITED_MJX_VERSION or digest != AUDITED_SOURCE_SHA256:
    raise RuntimeError(
        f"mjx_musc.sim.wrap replaces wrap_circle of mujoco-mjx {AUDITED_MJX_VERSION} "
        f"(source sha256 {AUDITED_SOURCE_SHA256[:12]}…); found mujoco-mjx {have} "
        f"(sha256 {digest[:12]}…): check docs/upstream_wrap.md against that version first")
  mjx_support.wrap_circle = wrap_circle


@contextlib.contextmanager
def upstream() -> Iterator[None]:
  """Trace with MJX's own ``wrap_circle`` inside the block (for comparisons).

  Only programs *traced* inside the block use it; jit caches them, so use a function
  jitted inside the block.
  """
  was = mjx_support.wrap_circle
  mjx_support.wrap_circle = UPSTREAM_WRAP_CIRCLE
  try:
    yield
  finally:
    mjx_support.wrap_circle = was
