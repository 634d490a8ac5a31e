"""Muscle-based compensation of a taught motion (paper §III-C, docs/design.md §5).

After a teaching (the original commands replayed while a human pushes), the robot
reproduces the modified motion by sending ``l_ref_t + Δl_t`` with ``Δl_t`` built from
three terms computed from muscle lengths and tensions only:

* ``Δl_e`` — the muscle tension limiter's relaxation recorded during teaching (eq. 3);
* ``Δl_h = −(h_l(θ_est, f_data) − h_l(θ_est, f_ref))`` with ``θ_est = h_θ(f_data, l_data)``
  — the hardware elongation: how much the muscle as hardware stretches when its tension
  changes from ``f_ref`` to ``f_data`` at the same joint angles (:func:`hardware_compensation`);
* ``Δl_s = −(l_comp(f_data) − l_comp(f_ref))`` — what muscle stiffness control added
  (:func:`software_compensation`).

The methods compared by the paper are sums of these terms (:data:`METHODS`, one entry
each); ``THETA`` is joint-based instead: ``CTRL(EST(teaching data))``, i.e. the commands
of the estimated joint angles, and is built by the caller with CTRL.

Beyond the paper, each muscle-based method has an ``-O`` twin (``ALL-O``, ``W-HS-O`` …)
whose terms are taken relative to the *measured* unpushed original instead of CTRL's
``f_ref``: ``Δl_h = −(h_l(θ_est, f_data) − h_l(θ_est, f_orig))``,
``Δl_s = −(l_comp(f_data) − l_comp(f_orig))``, ``Δl_e = Δl_e,data − Δl_e,orig``, with
``f_orig``, ``Δl_e,orig`` the load cells and limiter of the original motion played
without force (same commands, same limiter setting). Where the body model's ``h_l`` is
not exact, the unpushed arm's tensions differ from ``f_ref`` and the paper's terms
compensate that difference as if the human had caused it; the ``-O`` terms are zero
without a push (up to sensor noise).

The ``-T`` twins (``ALL-T`` …) drop the paper's assumption (i), that the reproduction's
tensions return to ``f_ref``: they take the terms relative to ``f_T``, CTRL's tensions at
the taught posture ``θ_est`` (what gravity needs there). Then
``l_ref + Δl_e + Δl_s + Δl_h = h_l(θ_est, f_T) + l_comp(f_T)`` up to ``h_l``'s error at
``f_data`` — the commands that hold ``θ_est`` with ``f_T`` — using only ``h_l``'s
differences, where THETA uses its absolute value.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_musc.sim.control import StiffnessControlParams, stiffness_compensation
from mjx_musc.errors import ConfigError

Array = jax.Array
TERMS = ("e", "h", "s")


@dataclasses.dataclass(frozen=True)
class Method:
  """A compensation method.

  Attributes:
    name: the paper's name (``ALL``, ``W-HS`` …).
    terms: which of ``Δl_e`` (``"e"``), ``Δl_h`` (``"h"``), ``Δl_s`` (``"s"``) it adds.
    joint_based: ``THETA``: the reproduction commands are CTRL of ``θ_est`` instead of
      ``l_ref + Δl`` (``terms`` is then empty).
    reference: what the terms are relative to: ``"ref"`` CTRL's ``f_ref`` (the paper),
      ``"orig"`` the measured unpushed original (``f_orig``, ``Δl_e,orig``; the ``-O``
      methods), ``"taught"`` the tensions ``f_T = CTRL(θ_est).f_ref`` that hold the
      taught posture (the ``-T`` methods; ``Δl_e`` as the paper's), ``"learned"`` a
      compensation network's output (``LEARNED``; ``terms`` empty).
  """

  name: str
  terms: frozenset[str]
  joint_based: bool = False
  reference: str = "ref"


def _method(name: str, terms: str = "", joint_based: bool = False) -> Method:
  return Method(name=name, terms=frozenset(terms), joint_based=joint_based)


_PAPER = (_method("ALL", "ehs"), _method("W-HS", "hs"), _method("W-ES", "es"),
          _method("W-HE", "he"), _method("W-H", "h"), _method("W-E", "e"), _method("W-S", "s"),
          _method("NONE"), _method("THETA", joint_based=True))
#: The paper's nine methods (§IV-B), in its order, then the ``-O`` twin of every one with
#: terms (relative to the measured original; ``ALL-O`` …) and the ``-T`` twin (relative to
#: the tensions CTRL gives the taught posture ``θ_est``; ``ALL-T`` …). Adding a method is
#: one entry.
#: Last, ``LEARNED``: a compensation network's ``Δl`` (:mod:`mjx_musc.protocol.learned`).
METHODS: dict[str, Method] = {m.name: m for m in _PAPER + tuple(
    Method(name=f"{m.name}-{suffix}", terms=m.terms, reference=ref)
    for suffix, ref in (("O", "orig"), ("T", "taught")) for m in _PAPER if m.terms)
    + (Method(name="LEARNED", terms=frozenset(), reference="learned"),)}


def get_methods(names: Sequence[str] | None = None) -> tuple[Method, ...]:
  """The methods named (default: the paper's nine, in its order).

  Raises:
    ConfigError: for an unknown name, listing the known ones.
  """
  if names is None:
    return _PAPER
  unknown = [n for n in names if n not in METHODS]
  if unknown:
    raise ConfigError(f"unknown compensation method(s) {unknown}; known: {list(METHODS)}")
  if len(set(names)) != len(names):
    raise ConfigError(f"compensation methods listed twice: {list(names)}")
  return tuple(METHODS[n] for n in names)


_REFERENCE_NEEDS = {"orig": "the measured unpushed original (f_orig)",
                    "taught": "CTRL's tensions at θ_est from the teaching data",
                    "learned": "a compensation network and the measured unpushed original"}


def check_paper_references(names: Sequence[str] | None, key: str, protocol: str, *,
                           also: Sequence[str] = ()) -> None:
  """Reject the methods whose terms need what ``protocol`` does not have: the ``-O``
  methods the measured original, the ``-T`` methods the teaching data itself (``also``:
  the references it does support besides the paper's).

  Raises:
    ConfigError: naming ``key`` and the methods.
  """
  for ref, what in _REFERENCE_NEEDS.items():
    bad = [m.name for m in get_methods(names) if m.reference == ref and ref not in also]
    if bad:
      raise ConfigError(f"{key}: {bad} take their terms relative to {what}, which "
                        f"{protocol} does not pass to the compensation; use the paper's "
                        "methods here")


@struct.dataclass
class CompensationTerms:
  """The three terms for every keyframe of a teaching (leading axes ``(..., T)``).

  Attributes:
    delta_l_e: ``(..., T, n)`` limiter relaxation ``Δl_e``, m.
    delta_l_h: ``(..., T, n)`` hardware-elongation compensation ``Δl_h``, m.
    delta_l_s: ``(..., T, n)`` stiffness-control compensation ``Δl_s``, m.
    theta_est: ``(..., T, n_joints)`` ``θ_est = h_θ(f_data, l_data)``, rad.
  """

  delta_l_e: Array
  delta_l_h: Array
  delta_l_s: Array
  theta_est: Array

  def term(self, name: str) -> Array:
    return {"e": self.delta_l_e, "h": self.delta_l_h, "s": self.delta_l_s}[name]


def hardware_compensation(h_l: Callable[[Array, Array], Array], theta_est: Array, f_data: Array,
                          f_ref: Array) -> Array:
  """``Δl_h = −(h_l(θ_est, f_data) − h_l(θ_est, f_ref))`` (paper §III-C), m.

  Args:
    h_l: the body model's ``h_l(θ, f)`` (batched over leading axes).
    theta_est: ``(..., n_joints)`` estimated joint angles.
    f_data: ``(..., n)`` tensions measured during teaching, N.
    f_ref: ``(..., n)`` tensions of the original motion, N.
  """
  return -(h_l(theta_est, f_data) - h_l(theta_est, f_ref))


def software_compensation(f_data: Array, f_ref: Array, stiffness: StiffnessControlParams
                          ) -> Array:
  """``Δl_s = −(l_comp(f_data) − l_comp(f_ref))`` (paper §III-C), m."""
  return -(stiffness_compensation(f_data, stiffness) - stiffness_compensation(f_ref, stiffness))


def compensation_terms(h_l: Callable[[Array, Array], Array],
                       h_theta: Callable[[Array, Array], Array],
                       stiffness: StiffnessControlParams, *, l_data: Array, f_data: Array,
                       f_ref: Array, delta_l_e: Array) -> CompensationTerms:
  """All three terms of a teaching from its muscle data.

  Args:
    h_l, h_theta: the body model (MAE or exact); ``h_theta(f, l) → θ``.
    stiffness: stiffness-control constants ``K``, ``f_bias``.
    l_data: ``(..., T, n)`` encoder lengths recorded in teaching, m.
    f_data: ``(..., T, n)`` load-cell tensions recorded in teaching, N.
    f_ref: ``(..., T, n)`` (or broadcastable) tensions of the original motion, N.
    delta_l_e: ``(..., T, n)`` limiter states recorded in teaching, m.
  """
  theta_est = h_theta(f_data, l_data)
  f_ref = jnp.broadcast_to(f_ref, f_data.shape)
  return CompensationTerms(
      delta_l_e=jnp.asarray(delta_l_e),
      delta_l_h=hardware_compensation(h_l, theta_est, f_data, f_ref),
      delta_l_s=software_compensation(f_data, f_ref, stiffness),
      theta_est=theta_est)


def method_delta_l(method: Method, terms: CompensationTerms,
                   muscle_mask: Array | None = None) -> Array:
  """``Δl`` of a muscle-based method: the sum of its terms, ``(..., T, n)``.

  Args:
    method: a method with ``joint_based`` false.
    terms: the teaching's terms.
    muscle_mask: ``(n,)`` 1 for muscles that are compensated, 0 for those left out
      (the paper's drawing task leaves two elbow muscles out); default all.

  Raises:
    ConfigError: for a joint-based method (THETA has no ``Δl``), or an ``-O``/``-T`` one
      (its terms are not the paper's: :func:`all_delta_l` with its own terms).
  """
  if method.joint_based:
    raise ConfigError(f"method {method.name} is joint-based: its commands come from CTRL of "
                      "θ_est, not from l_ref + Δl")
  if method.reference != "ref":
    raise ConfigError(f"method {method.name} takes its terms relative to "
                      f"{_REFERENCE_NEEDS[method.reference]}, not f_ref: use all_delta_l")
  total = jnp.zeros_like(terms.delta_l_e)
  for t in TERMS:
    if t in method.terms:
      total = total + terms.term(t)
  if muscle_mask is not None:
    total = total * jnp.asarray(muscle_mask, total.dtype)
  return total


def method_matrix(methods: Sequence[Method]) -> np.ndarray:
  """``(M, 3)`` 0/1 weights of ``(Δl_e, Δl_h, Δl_s)`` per method (THETA: zeros): the
  muscle-based methods as one ``einsum`` over a stacked term array (vmap-friendly)."""
  return np.asarray([[float(t in m.terms) for t in TERMS] for m in methods], np.float32)


def all_delta_l(methods: Sequence[Method], terms: CompensationTerms,
                muscle_mask: Array | None = None,
                terms_orig: CompensationTerms | None = None,
                terms_taught: CompensationTerms | None = None,
                learned: Array | None = None) -> Array:
  """``Δl`` of every method at once, ``(M, ..., T, n)`` (zeros for joint-based ones).

  ``terms_orig``: the terms relative to the measured original, for the ``-O`` methods;
  ``terms_taught``: relative to CTRL's tensions at ``θ_est``, for the ``-T`` methods;
  ``learned``: ``(..., T, n)`` the compensation network's ``Δl``, for ``LEARNED`` (each
  required when there are such methods).

  Raises:
    ConfigError: ``-O`` methods without ``terms_orig``, ``-T`` ones without
      ``terms_taught``, ``LEARNED`` without ``learned``.
  """
  def matrix_term(group: Sequence[Method], t: CompensationTerms) -> Array:
    stacked = jnp.stack([t.delta_l_e, t.delta_l_h, t.delta_l_s])  # (3, ..., T, n)
    return jnp.tensordot(jnp.asarray(method_matrix(group)), stacked, axes=1)

  out = matrix_term(methods, terms)
  for ref, other, what in (("orig", terms_orig, "the measured unpushed original (f_orig), "
                            "which this protocol does not play"),
                           ("taught", terms_taught, "CTRL's tensions at θ_est")):
    rows = np.asarray([m.reference == ref for m in methods])
    if not rows.any():
      continue
    if other is None:
      raise ConfigError(f"method(s) {[m.name for m, o in zip(methods, rows) if o]} need "
                        f"{what}")
    # These rows from their own terms; the others exactly as before.
    out = jnp.where(jnp.asarray(rows).reshape((-1,) + (1,) * (out.ndim - 1)),
                    matrix_term(methods, other), out)
  rows = np.asarray([m.reference == "learned" for m in methods])
  if rows.any():
    if learned is None:
      raise ConfigError(f"method(s) {[m.name for m, o in zip(methods, rows) if o]} need a "
                        "compensation network (experiment.compensation.checkpoint)")
    out = jnp.where(jnp.asarray(rows).reshape((-1,) + (1,) * (out.ndim - 1)),
                    jnp.asarray(learned, out.dtype)[None], out)
  if muscle_mask is not None:
    out = out * jnp.asarray(muscle_mask, out.dtype)
  return out


@struct.dataclass
class ReproductionError:
  """How far a reproduction is from its teaching (paper §IV's ``E``), in degrees.

  Attributes:
    E: ``(...)`` mean over keyframes of the Euclidean norm over joints of
      ``θ_data_t − θ_rep_t``.
    per_joint: ``(..., n_joints)`` mean over keyframes of ``|θ_data_t − θ_rep_t|``.
    series: ``(..., T)`` the norm over joints at each keyframe.
  """

  E: Array
  per_joint: Array
  series: Array


def reproduction_error(theta_data: Array, theta_rep: Array) -> ReproductionError:
  """``E = mean_t ‖θ_data_t − θ_rep_t‖₂`` (degrees; norm over joints), per joint and per
  keyframe.

  Args:
    theta_data: ``(..., T, n_joints)`` joint angles of the teaching (hidden truth), rad.
    theta_rep: ``(..., T, n_joints)`` joint angles of the reproduction, rad.
  """
  diff = jnp.rad2deg(jnp.asarray(theta_data) - jnp.asarray(theta_rep))
  series = jnp.linalg.norm(diff, axis=-1)
  return ReproductionError(E=series.mean(-1), per_joint=jnp.abs(diff).mean(-2), series=series)
