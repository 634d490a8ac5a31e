"""Sensor data sets for the Musculoskeletal AutoEncoder (docs/design.md §4), from batched rollouts.

:func:`collect` runs random keyframed motions of the body in MJX and records, at keyframe
rate, the triple the MAE relates:

* ``θ`` = :attr:`Recording.theta <mjx_musc.sim.simulate.Recording.theta>` — joint angles,
  hidden ground truth (on the real robot: vision/markers), the MAE's label;
* ``f`` = :attr:`Recording.f` — the load-cell tensions (with noise and bias);
* ``l`` = :attr:`Recording.l` — the motor-side muscle lengths (encoders).

One scenario is ``n_keyframes`` keyframes (0.2 s each) split into *segments* of
``keyframes_per_target`` keyframes. Segment ``j`` has a random reachable target posture
``θ_j`` (:func:`mjx_musc.model.scenarios.random_postures`) and a random co-contraction level
``f_min,j`` (uniform in ``f_min_range``): its exact-model CTRL command is
``l_cmd,j = h_l(θ_j, f_ref,j) + l_comp(f_ref,j)`` with ``f_ref,j`` from the tension solve
over ``f ≥ f_min,j``. Within a segment the keyframed command moves linearly from
``l_cmd,j−1`` to ``l_cmd,j`` over ``move_keyframes`` keyframes, then holds (a rest phase).
Random smooth pushes (:func:`mjx_musc.sim.human.sample_push_profile`, norm up to a per-scenario
maximum uniform in ``[0, max_force]``; ``no_force_fraction`` of the scenarios get none) act
at the force site at random times, so a scenario mixes motions, pushed holds and free holds.

Every keyframe is kept, including those during a posture change: the relation the MAE
learns, ``l = L(θ) − g⁻¹(f)`` (up to the element's viscous term ``c·ė`` and the load-cell
noise), holds at every instant — the muscles are in series with the skeleton — so moving
samples are valid and widen the coverage of postures between targets. ``drop_after_change``
drops the first keyframes of every segment for users who prefer quasi-static data only.

A target whose exact-model command is non-finite (possible on a user's MJCF whose
geometry defeats the tension solve) is replaced: each scenario draws ``spare_targets``
extra targets and uses them, in order, in place of such targets
(``metadata["redrawn_targets"]`` counts them; 0 on the default arm).

Rollouts that produce NaN/inf (:func:`mjx_musc.sim.simulate.find_nonfinite`) are dropped
whole and their scenario indices are listed in ``metadata["rejected_scenarios"]``
(and printed); beyond ``max_reject_fraction`` :func:`collect` raises instead.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib
import sys
import time
import zipfile
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from mjx_musc import batching, runs
from mjx_musc.schema import check_nonneg, check_pair, check_positive
from mjx_musc.model import body_model, scenarios
from mjx_musc.sim import human, muscle, rollouts, simulate
from mjx_musc.sim.body import Body
from mjx_musc.errors import ConfigError, NonFiniteRolloutError
from mjx_musc.sim.params import ControllerConfig, SimParams, broadcast_params, validate_params


@dataclasses.dataclass
class MAEDataConfig:
  """Training data of the MAE (:func:`mjx_musc.model.datasets.collect`).

  Attributes:
    n_scenarios: rollouts of random keyframed motions with pushes and rest phases.
    n_keyframes: keyframes per rollout (one ``(θ, f, l)`` sample each).
    batch_size: rollouts per compiled batch.
    keyframes_per_target: keyframes per random target posture.
    move_keyframes: keyframes the command takes to reach a new target.
    f_min_range: ``[lo, hi]`` range of the per-target co-contraction level, N.
    max_force: largest push norm, N.
    no_force_fraction: share of rollouts without pushes.
    n_pushes: pushes per rollout.
    split: ``[train, val, test]`` fractions, split by rollout (scenario).
    analytic_samples: samples of the nominal geometric model ``l = L(θ) − g⁻¹(f)``
      added to the training set (the paper's initial MAE comes from the geometric
      model); 0 trains on the rollouts alone.
  """

  n_scenarios: int = 384
  n_keyframes: int = 50
  batch_size: int = 128
  keyframes_per_target: int = 5
  move_keyframes: int = 2
  f_min_range: list[float] = dataclasses.field(default_factory=lambda: [15.0, 60.0])
  max_force: float = 50.0
  no_force_fraction: float = 0.25
  n_pushes: int = 3
  split: list[float] = dataclasses.field(default_factory=lambda: [0.8, 0.1, 0.1])
  analytic_samples: int = 20000


def check_mae_data(d: MAEDataConfig, where: str) -> None:
  """Range checks of the MAE's training data (``where``: its dotted key)."""
  for key in ("n_scenarios", "n_keyframes", "batch_size", "keyframes_per_target", "n_pushes"):
    check_positive(f"{where}.{key}", getattr(d, key))
  for key in ("move_keyframes", "max_force", "analytic_samples"):
    check_nonneg(f"{where}.{key}", getattr(d, key))
  if d.move_keyframes > d.keyframes_per_target:
    raise ConfigError(f"{where}.move_keyframes must be <= keyframes_per_target "
                      f"({d.keyframes_per_target}), got {d.move_keyframes}")
  if not 0 <= d.no_force_fraction <= 1:
    raise ConfigError(f"{where}.no_force_fraction must be in [0, 1], got "
                      f"{d.no_force_fraction}")
  check_pair(f"{where}.f_min_range", d.f_min_range, strict_low=False)
  if (len(d.split) != 3 or any(v < 0 for v in d.split) or abs(sum(d.split) - 1) > 1e-6
          or d.split[0] <= 0 or d.split[2] <= 0):
    raise ConfigError(f"{where}.split must be [train, val, test] fractions >= 0 "
                      f"summing to 1 with train, test > 0, got {d.split}")


Array = jax.Array
FORMAT = "mjx_musc.dataset/1"
ARRAYS = ("theta", "f", "l", "scenario", "keyframe", "external_force")
METADATA_KEY = "__metadata__"


@dataclasses.dataclass(frozen=True, eq=False)
class Dataset:
  """Samples ``(θ, f, l)`` at keyframe rate, with where each came from.

  Attributes:
    theta: ``(N, n_joints)`` joint angles, rad (hidden ground truth, the MAE label).
    f: ``(N, n)`` load-cell tensions, N.
    l: ``(N, n)`` encoder muscle lengths (motor side), m.
    scenario: ``(N,)`` index of the scenario (rollout) the sample belongs to.
    keyframe: ``(N,)`` keyframe index within its scenario.
    external_force: ``(N, 3)`` the simulated human's force at the sample, N.
    metadata: JSON-able facts: ``muscle_names``, ``joint_names``, ``realism``, ``seed``,
      ``counts``, ``settings``, ``rejected_scenarios``, ...
  """

  theta: np.ndarray
  f: np.ndarray
  l: np.ndarray
  scenario: np.ndarray
  keyframe: np.ndarray
  external_force: np.ndarray
  metadata: Mapping[str, Any] = dataclasses.field(default_factory=dict)

  def __post_init__(self):
    n = self.theta.shape[0]
    for name in ARRAYS:
      a = getattr(self, name)
      if a.shape[0] != n:
        raise ConfigError(f"Dataset.{name}: {a.shape[0]} samples, theta has {n}")
    if self.f.shape != self.l.shape:
      raise ConfigError(f"Dataset: f {self.f.shape} and l {self.l.shape} differ in shape")

  def __len__(self) -> int:
    return int(self.theta.shape[0])

  @property
  def n_joints(self) -> int:
    return int(self.theta.shape[1])

  @property
  def n_muscles(self) -> int:
    return int(self.f.shape[1])

  @property
  def scenarios(self) -> np.ndarray:
    """Sorted unique scenario indices."""
    return np.unique(self.scenario)

  def subset(self, index: np.ndarray, **metadata: Any) -> Dataset:
    """The samples at ``index`` (integer or boolean), metadata updated by ``metadata``."""
    meta = dict(self.metadata)
    meta.update(metadata)
    return Dataset(**{k: getattr(self, k)[index] for k in ARRAYS}, metadata=meta)


def concatenate(datasets: Sequence[Dataset], **metadata: Any) -> Dataset:
  """Stack data sets (metadata from the first, updated by ``metadata``).

  Scenario indices are kept as they are; offset them first if they would collide.
  """
  if not datasets:
    raise ConfigError("concatenate: no data sets")
  shapes = {(d.n_joints, d.n_muscles) for d in datasets}
  if len(shapes) > 1:
    raise ConfigError(f"concatenate: data sets of different (n_joints, n_muscles) {shapes}")
  meta = dict(datasets[0].metadata)
  meta.update(metadata)
  return Dataset(**{k: np.concatenate([getattr(d, k) for d in datasets]) for k in ARRAYS},
                 metadata=meta)


# ------------------------------------------------------------------------------ collect


def segment_schedule(n_keyframes: int, keyframes_per_target: int, move_keyframes: int
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
  """Which target each keyframe heads for and how far along the move it is.

  Returns:
    ``(segment, weight, offset)``, each ``(n_keyframes,)``: keyframe ``k`` commands
    ``l_cmd,seg−1 + weight·(l_cmd,seg − l_cmd,seg−1)`` (segment 0 starts at rest at its
    target: weight 1); ``offset`` is ``k`` minus the segment's first keyframe.
  """
  k = np.arange(n_keyframes)
  seg = k // keyframes_per_target
  offset = k - seg * keyframes_per_target
  weight = np.minimum(1.0, (offset + 1) / max(move_keyframes, 1))
  weight = np.where(seg == 0, 1.0, weight)
  return seg, weight.astype(np.float32), offset


def _realism_summary(params: SimParams) -> dict[str, float]:
  r = params.realism
  first = lambda x: float(np.asarray(x).reshape(-1)[0])
  return {
      "joint_friction": first(r.joint_friction),
      "joint_friction_velocity": first(r.joint_friction_velocity),
      "tendon_friction": first(r.tendon_friction),
      "tendon_friction_velocity": first(r.tendon_friction_velocity),
      "sensor_noise_std": first(r.sensor_noise_std),
      "sensor_bias": first(r.sensor_bias),
      "elastic_degradation": 1.0 - first(params.muscle.stiffness_scale),
      "stiffness_K": first(params.stiffness.stiffness),
      "f_bias": first(params.stiffness.f_bias),
  }


def collect(
    body: Body,
    params: SimParams,
    *,
    n_scenarios: int,
    n_keyframes: int,
    seed: int,
    batch_size: int = 64,
    keyframes_per_target: int = 5,
    move_keyframes: int = 2,
    f_min_range: tuple[float, float] = (15.0, 60.0),
    max_force: float = 50.0,
    no_force_fraction: float = 0.25,
    n_pushes: int = 3,
    push_duration: tuple[float, float] = (0.5, 2.0),
    push_bandwidth: float = 1.0,
    drop_after_change: int = 0,
    max_reject_fraction: float = 0.05,
    spare_targets: int = 2,
    controller: ControllerConfig | None = None,
    verbose: bool = True,
    callback: Callable[[dict[str, Any]], None] | None = None,
    backend: str = "mjx",
) -> Dataset:
  """Gather ``(θ, f, l)`` from random keyframed motions with pushes (module docstring).

  Scenario ``i`` draws its randomness from ``fold_in(PRNGKey(seed), i)``, so the data
  do not depend on ``batch_size``. Rollouts run ``batch_size`` scenarios at a time
  (one compile; the last chunk is padded and the padding dropped).

  Args:
    body: the simulated body.
    params: unbatched :class:`SimParams` of the simulated hardware (realism knobs
      included); also the nominal constants of the exact-model commands.
    n_scenarios: number of rollouts.
    n_keyframes: keyframes per rollout (0.2 s each by default).
    seed: PRNG seed.
    batch_size: scenarios per compiled rollout call (bounds memory).
    keyframes_per_target: keyframes per segment (one random target posture each).
    move_keyframes: keyframes a segment takes to move its command to the new target.
    f_min_range: range of the per-segment co-contraction ``f_min``, N.
    max_force: largest push norm, N (per scenario: uniform in ``[0, max_force]``).
    no_force_fraction: fraction of scenarios without external force.
    n_pushes: pushes per scenario (random times; outside them the arm is free).
    push_duration: range of push durations, s.
    push_bandwidth: highest wobble frequency of a push, Hz.
    drop_after_change: drop this many first keyframes of every segment but the first
      (0 keeps every keyframe, see the module docstring).
    max_reject_fraction: raise if more than this fraction of rollouts is non-finite.
    spare_targets: extra random targets drawn per scenario to replace targets whose
      exact-model command is non-finite.
    controller: controller periods (keyframe period); default :class:`ControllerConfig`.
    verbose: print one line per chunk.
    callback: called after every chunk with a dict ``chunk``, ``n_chunks``,
      ``scenarios_done``, ``samples``, ``rejected``, ``elapsed_s``.
    backend: the rollouts' engine, ``"mjx"`` or ``"c"`` (:mod:`mjx_musc.sim.rollouts`).

  Returns:
    The :class:`Dataset`.

  Raises:
    ConfigError: on bad arguments.
    NonFiniteRolloutError: if too many rollouts are non-finite.
  """
  _check_collect_args(n_scenarios, n_keyframes, batch_size, keyframes_per_target,
                      move_keyframes, f_min_range, max_force, no_force_fraction, n_pushes,
                      drop_after_change, max_reject_fraction)
  if int(spare_targets) != spare_targets or spare_targets < 0:
    raise ConfigError(f"collect: spare_targets must be an integer >= 0, got {spare_targets}")
  validate_params(params, body.n_muscles, body.mj_model.nv)
  spec = simulate.rollout_spec(body, n_keyframes, controller)
  n_targets = -(-n_keyframes // keyframes_per_target)
  seg, weight, offset = segment_schedule(n_keyframes, keyframes_per_target, move_keyframes)
  keep_k = (seg == 0) | (offset >= drop_after_change)
  batch = min(rollouts.chunk_for(backend, batch_size), n_scenarios)
  n_chunks = -(-n_scenarios // batch)
  # Host NumPy, like every chunk's scenario below: the rollout's inputs enter each chunk
  # placed the same way (uncommitted, from the host), whatever device and JAX version
  # decide about the placement of the eager ops' outputs that built them (a committed
  # argument lowers another module and compiles the rollout again; docs/design.md §6.8).
  pb = _host(broadcast_params(params, batch))
  base = jax.random.PRNGKey(seed)
  nj = len(body.spec.qpos_adr)
  horizon = jnp.asarray(spec.duration, jnp.float32)
  out: dict[str, list[np.ndarray]] = {k: [] for k in ARRAYS}
  rejected: list[int] = []
  redrawn = 0
  t0 = time.perf_counter()
  for c in range(n_chunks):
    idx = np.minimum(np.arange(c * batch, (c + 1) * batch), n_scenarios - 1)
    keys = jax.vmap(lambda i: jax.random.fold_in(base, i))(jnp.asarray(idx))
    ks = jax.vmap(lambda k: jax.random.split(k, 6))(keys)  # (B, 6, 2)
    n_draw = n_targets + spare_targets
    thetas = jax.vmap(lambda k: scenarios.random_postures(k, body, n_draw))(ks[:, 0])
    f_mins = jax.vmap(lambda k: jax.random.uniform(
        k, (n_draw,), minval=f_min_range[0], maxval=f_min_range[1]))(ks[:, 1])
    l_cmd, l0, _ = jax.device_get(scenarios.batch_posture_commands(
        body, params, thetas.reshape(-1, nj), f_mins.reshape(-1), backend=backend))
    l_cmd, l0 = l_cmd.reshape(batch, n_draw, -1), l0.reshape(batch, n_draw, -1)
    thetas = np.asarray(thetas)
    # A target whose exact-model command is non-finite (see module docstring) is
    # replaced by the scenario's next finite spare.
    pick, n_redrawn = _finite_targets(np.isfinite(l_cmd).all(-1) & np.isfinite(l0).all(-1),
                                      n_targets)
    redrawn += int(n_redrawn[np.arange(batch) < n_scenarios - c * batch].sum())
    rows_b = np.arange(batch)[:, None]
    l_cmd, l0, thetas = l_cmd[rows_b, pick], l0[rows_b, pick], thetas[rows_b, pick]
    prev = l_cmd[:, np.maximum(seg - 1, 0)]
    commands = prev + weight[None, :, None] * (l_cmd[:, seg] - prev)
    scale = jax.vmap(lambda k: jax.random.uniform(k))(ks[:, 2]) * max_force
    free = jax.vmap(lambda k: jax.random.uniform(k))(ks[:, 3]) < no_force_fraction
    pushes = scenarios.sample_pushes(ks[:, 4], horizon, jnp.where(free, 0.0, scale),
                                     n_pushes=n_pushes,
                                     duration=tuple(map(float, push_duration)),
                                     bandwidth=float(push_bandwidth))
    scen = simulate.Scenario(
        qpos0=jax.vmap(lambda th: scenarios.full_qpos(body, th))(thetas[:, 0]),
        l0=l0[:, 0], commands=commands, push=pushes,
        hand=jax.vmap(lambda _: human.no_hand(n_keyframes))(jnp.arange(batch)),
        key=ks[:, 5], delta_l_e0=jnp.zeros_like(l0[:, 0]))
    scen = _host(scen)  # the same placement in every chunk (see pb above)
    rec = rollouts.recording(rollouts.batch_rollout_chunks(
        body, pb, scen, spec, chunk=batch, keep=rollouts.ALL_SIGNALS, backend=backend))
    real = np.arange(batch) < (n_scenarios - c * batch)
    bad, signals = simulate.find_nonfinite(rec)
    ok = real.copy()
    ok[bad] = False
    bad_global = [int(idx[b]) for b in bad if real[b]]
    if bad_global:
      rejected += bad_global
      print(f"collect: dropped non-finite rollouts, scenarios {bad_global} (signals "
            f"{signals})", file=sys.stderr)
    rows = np.where(ok)[0]
    kk = np.where(keep_k)[0]
    take = lambda x: np.asarray(x)[rows][:, kk].reshape((rows.size * kk.size,) + x.shape[2:])
    out["theta"].append(take(rec.theta).astype(np.float32))
    out["f"].append(take(rec.f).astype(np.float32))
    out["l"].append(take(rec.l).astype(np.float32))
    out["external_force"].append(take(rec.external_force).astype(np.float32))
    out["scenario"].append(np.repeat(idx[rows], kk.size).astype(np.int32))
    out["keyframe"].append(np.tile(kk, rows.size).astype(np.int32))
    info = dict(chunk=c + 1, n_chunks=n_chunks, scenarios_done=int(min((c + 1) * batch,
                                                                       n_scenarios)),
                samples=int(sum(a.shape[0] for a in out["theta"])), rejected=len(rejected),
                elapsed_s=time.perf_counter() - t0)
    if verbose:
      print(f"collect: chunk {info['chunk']}/{n_chunks}, {info['scenarios_done']} scenarios, "
            f"{info['samples']} samples, {len(rejected)} rejected, "
            f"{info['elapsed_s']:.1f} s", flush=True)
    if callback is not None:
      callback(info)
  if len(rejected) > max_reject_fraction * n_scenarios:
    raise NonFiniteRolloutError(rejected, ["(see stderr)"],
                                f"collect: more than {max_reject_fraction:.0%} of rollouts")
  arrays = {k: np.concatenate(v) for k, v in out.items()}
  metadata = {
      "format": FORMAT,
      "source": "rollouts",
      "muscle_names": list(body.spec.muscle_names),
      "joint_names": list(body.spec.joint_names),
      "mjcf": str(body.config.mjcf),
      "realism": _realism_summary(params),
      "seed": int(seed),
      "keyframe_period": spec.keyframe_period,
      "counts": {"n_scenarios": int(n_scenarios), "n_kept": int(n_scenarios - len(rejected)),
                 "n_rejected": len(rejected), "n_keyframes": int(n_keyframes),
                 "n_samples": int(arrays["theta"].shape[0]),
                 "keyframes_kept_per_scenario": int(kk.size)},
      "rejected_scenarios": rejected,
      "redrawn_targets": redrawn,
      "settings": {"keyframes_per_target": keyframes_per_target,
                   "move_keyframes": move_keyframes, "f_min_range": list(f_min_range),
                   "max_force": max_force, "no_force_fraction": no_force_fraction,
                   "n_pushes": n_pushes, "push_duration": list(push_duration),
                   "push_bandwidth": push_bandwidth, "drop_after_change": drop_after_change,
                   "spare_targets": spare_targets, "batch_size": batch},
      "collect_s": time.perf_counter() - t0,
  }
  return Dataset(**arrays, metadata=metadata)


def _host(tree: Any) -> Any:
  """``tree``'s leaves as host NumPy arrays (values unchanged)."""
  return jax.tree.map(np.asarray, jax.device_get(tree))


def _finite_targets(ok: np.ndarray, n_targets: int) -> tuple[np.ndarray, np.ndarray]:
  """Per scenario, the first ``n_targets`` draws whose command is finite (in order).

  Args:
    ok: ``(B, n_targets + spares)`` whether each drawn target's command is finite.

  Returns:
    ``(pick (B, n_targets) indices, number of replaced targets (B,))``; with too few
    finite draws the last picks stay non-finite (the rollout is then rejected).
  """
  order = np.argsort(~ok, axis=1, kind="stable")[:, :n_targets]
  return order, (~ok[:, :n_targets]).sum(axis=1)


def _check_collect_args(n_scenarios, n_keyframes, batch_size, keyframes_per_target,
                        move_keyframes, f_min_range, max_force, no_force_fraction, n_pushes,
                        drop_after_change, max_reject_fraction) -> None:
  for name, v in dict(n_scenarios=n_scenarios, n_keyframes=n_keyframes,
                      batch_size=batch_size, keyframes_per_target=keyframes_per_target,
                      n_pushes=n_pushes).items():
    if int(v) != v or v <= 0:
      raise ConfigError(f"collect: {name} must be a positive integer, got {v}")
  if not 0 <= move_keyframes <= keyframes_per_target:
    raise ConfigError(f"collect: move_keyframes must be in [0, keyframes_per_target="
                      f"{keyframes_per_target}], got {move_keyframes}")
  if not 0 <= drop_after_change < keyframes_per_target:
    raise ConfigError(f"collect: drop_after_change must be in [0, keyframes_per_target), "
                      f"got {drop_after_change}")
  lo, hi = f_min_range
  if not 0 <= lo <= hi:
    raise ConfigError(f"collect: f_min_range must be 0 <= lo <= hi, got {f_min_range}")
  if max_force < 0:
    raise ConfigError(f"collect: max_force must be >= 0, got {max_force}")
  if not 0 <= no_force_fraction <= 1:
    raise ConfigError(f"collect: no_force_fraction must be in [0, 1], got {no_force_fraction}")
  if not 0 <= max_reject_fraction <= 1:
    raise ConfigError(f"collect: max_reject_fraction must be in [0, 1], got "
                      f"{max_reject_fraction}")


@jax.jit
def _static_lengths(body: Body, params: SimParams, thetas: Array, f: Array) -> Array:
  lengths = jax.vmap(lambda th: body_model.tendon_lengths(body, th))(thetas)
  return lengths - muscle.elongation_at_tension(f, params.muscle)


def analytic_samples(body: Body, params: SimParams, *, n_samples: int, seed: int,
                     f_range: tuple[float, float] = (10.0, 300.0)) -> Dataset:
  """Samples of the exact static relation, without simulating: ``l = L(θ) − g⁻¹(f)``.

  ``θ`` uniform in the reachable posture range, true tensions uniform in ``f_range``
  (independently per muscle), ``l`` from the elastic element of ``params`` (so
  ``elastic_degradation`` shifts it), and ``f`` the load-cell reading
  ``f + bias + σ·ε`` of ``params.realism``. No friction, dynamics or balance: a cheap,
  clean data set for tests, sanity checks and pretraining; every sample is its own
  scenario.
  """
  if int(n_samples) != n_samples or n_samples <= 0:
    raise ConfigError(f"analytic_samples: n_samples must be a positive integer, got {n_samples}")
  validate_params(params, body.n_muscles, body.mj_model.nv)
  k_th, k_f, k_noise = jax.random.split(jax.random.PRNGKey(seed), 3)
  thetas = scenarios.random_postures(k_th, body, n_samples)
  f_true = jax.random.uniform(k_f, (n_samples, body.n_muscles), minval=f_range[0],
                              maxval=f_range[1])
  l = batching.map_chunks(lambda th, f: _static_lengths(body, params, th, f), thetas, f_true)
  r = params.realism
  f_meas = f_true + r.sensor_bias + r.sensor_noise_std * jax.random.normal(k_noise, f_true.shape)
  idx = np.arange(n_samples, dtype=np.int32)
  meta = {"format": FORMAT, "source": "analytic", "muscle_names": list(body.spec.muscle_names),
          "joint_names": list(body.spec.joint_names), "mjcf": str(body.config.mjcf),
          "realism": _realism_summary(params), "seed": int(seed),
          "counts": {"n_scenarios": int(n_samples), "n_samples": int(n_samples)},
          "settings": {"f_range": list(f_range)}}
  return Dataset(theta=np.asarray(thetas, np.float32), f=np.asarray(f_meas, np.float32),
                 l=np.asarray(l, np.float32), scenario=idx, keyframe=np.zeros_like(idx),
                 external_force=np.zeros((n_samples, 3), np.float32), metadata=meta)


# -------------------------------------------------------------------------------- split


def split(dataset: Dataset, fractions: Sequence[float] = (0.8, 0.1, 0.1), *, seed: int = 0
          ) -> tuple[Dataset, ...]:
  """Split BY SCENARIO: every scenario's samples go to exactly one part.

  The scenarios are shuffled with ``seed`` and cut at the cumulative ``fractions``
  (rounded; each part gets at least one scenario when there are enough).

  Returns:
    One :class:`Dataset` per fraction (``metadata["split"]`` names it).

  Raises:
    ConfigError: if the fractions are negative, do not sum to 1, or there are fewer
      scenarios than non-zero fractions.
  """
  fr = np.asarray(fractions, dtype=float)
  if fr.ndim != 1 or fr.size == 0 or (fr < 0).any() or abs(fr.sum() - 1.0) > 1e-6:
    raise ConfigError(f"split: fractions must be >= 0 and sum to 1, got {list(fractions)}")
  ids = dataset.scenarios
  n_parts = int((fr > 0).sum())
  if ids.size < n_parts:
    raise ConfigError(f"split: {ids.size} scenarios cannot fill {n_parts} parts")
  perm = np.random.default_rng(seed).permutation(ids)
  counts = np.floor(fr * ids.size).astype(int)
  counts[(fr > 0) & (counts == 0)] = 1
  while counts.sum() > ids.size:  # take back from the largest part
    counts[np.argmax(counts)] -= 1
  rest = ids.size - counts.sum()
  order = np.argsort(-(fr * ids.size - np.floor(fr * ids.size)))
  for j in order[:rest]:
    counts[j] += 1
  bounds = np.concatenate([[0], np.cumsum(counts)])
  names = ("train", "val", "test") if fr.size == 3 else tuple(f"part{j}" for j in range(fr.size))
  parts = []
  for j in range(fr.size):
    chosen = perm[bounds[j]:bounds[j + 1]]
    mask = np.isin(dataset.scenario, chosen)
    parts.append(dataset.subset(mask, split=names[j], split_seed=int(seed),
                                split_scenarios=sorted(int(s) for s in chosen)))
  return tuple(parts)


# --------------------------------------------------------------------------- save / load


def save_dataset(path: str | pathlib.Path, ds: Dataset) -> pathlib.Path:
  """Write ``ds`` as one NPZ (atomic): the arrays + the metadata as a JSON string.

  The metadata rides inside the NPZ as a 0-d unicode array ``__metadata__`` (no pickle),
  so data and metadata are replaced together.
  """
  arrays = {k: getattr(ds, k) for k in ARRAYS}
  meta = dict(ds.metadata)
  meta.setdefault("format", FORMAT)
  arrays[METADATA_KEY] = np.asarray(json.dumps(runs._jsonable(meta), allow_nan=False))
  return runs.save_npz(path, arrays)


def load_dataset(path: str | pathlib.Path) -> Dataset:
  """Read a data set written by :func:`save_dataset` (``allow_pickle=False``).

  Raises:
    ConfigError: naming the file if it is missing, unreadable, not a data set or
      inconsistent.
  """
  path = pathlib.Path(path)
  if not path.is_file():
    raise ConfigError(f"dataset file {path} does not exist")
  try:
    arrays = runs.load_npz(path)
  except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
    raise ConfigError(f"dataset file {path} is not a readable NPZ: {e}") from e
  missing = [k for k in (*ARRAYS, METADATA_KEY) if k not in arrays]
  if missing:
    raise ConfigError(f"dataset file {path} is not an mjx_musc data set (missing {missing})")
  try:
    meta = json.loads(str(arrays[METADATA_KEY]))
  except (json.JSONDecodeError, TypeError) as e:
    raise ConfigError(f"dataset file {path}: corrupt metadata: {e}") from e
  try:
    return Dataset(**{k: arrays[k] for k in ARRAYS}, metadata=meta)
  except ConfigError as e:
    raise ConfigError(f"dataset file {path}: {e}") from e

