"""The MAE experiment's closed-loop CTRL check and its online update (``experiment=mae``).

:func:`closed_loop_ctrl` sends CTRL's ``l_ref`` for random targets ``θ_ref`` to the simulated
arm and measures ``|θ − θ_ref|`` after settling (``experiment.ctrl``, :class:`MAECtrlConfig`).

:func:`online_stage` changes the simulated arm — every elastic element
``online.elastic_degradation`` softer, and one muscle's element ``online.fault_softening``
softer (``online.fault_muscle``) — gathers rollouts of the changed arm, updates the MAE
from the first ``n`` of half of them for each ``n`` of ``online.curve`` and measures, before
and after, on the changed arm: the closed-loop CTRL error, EST, ``h_l`` and ``h_f`` on the
other half, and why CTRL moves — ``h_l``'s error at CTRL's own ``(θ_ref, f_ref)`` and the
error of its moment arms ``G = ∂h_l/∂θ`` there, both against the changed arm's exact
static relation; on the nominal arm: EST and ``h_l`` on the nominal test data (forgetting).
Beside them: CTRL through the exact changed body (the floor any update can reach) and
the nominal arm's CTRL error. The update is ``online.methods[0]`` (``elastic``:
:func:`mjx_musc.model.mae_training.fit_elastic_correction`; ``full``:
:func:`mjx_musc.model.mae_training.online_update`), the other methods measured beside it
with all the update rollouts. docs/mae.md has the measured numbers.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib.figure import Figure

from mjx_musc.model import body_model, datasets, mae, mae_training, scenarios
from mjx_musc.model.body_model import BodyModel
from mjx_musc.model.datasets import MAEDataConfig
from mjx_musc.model.mae_training import MAEOnlineConfig
from mjx_musc.report import plotting
from mjx_musc.runners.demo import simulate_batch
from mjx_musc.runners.lifecycle import Progress
from mjx_musc.runs import RunDir
from mjx_musc.schema import check_nonneg, check_positive
from mjx_musc.sim import human, simulate
from mjx_musc.sim.body import Body, unknown_name
from mjx_musc.sim.params import ControllerConfig, SimParams

Array = jax.Array

@dataclasses.dataclass
class MAECtrlConfig:
  """Closed-loop check of CTRL (:func:`mjx_musc.model.body_model.ctrl` through the MAE).

  Attributes:
    n_postures: random reachable targets ``θ_ref``.
    f_min: lower tension bound of the tension solve, N.
    iterations: projected-gradient iterations of the solve.
    reg: ``λ`` of the solve's ``‖f‖²`` term.
    move_keyframes: keyframes the command takes from the start posture to ``l_ref``.
    settle_keyframes: keyframes held at ``l_ref`` before ``θ`` is measured.
  """

  n_postures: int = 100
  f_min: float = 20.0
  iterations: int = 400
  reg: float = 1e-6
  move_keyframes: int = 2
  settle_keyframes: int = 15


def check_closed_loop(c: MAECtrlConfig, where: str) -> None:
  """Range checks of the closed-loop CTRL check (``where``: its dotted key)."""
  for key in ("n_postures", "iterations", "settle_keyframes"):
    check_positive(f"{where}.{key}", getattr(c, key))
  for key in ("f_min", "reg", "move_keyframes"):
    check_nonneg(f"{where}.{key}", getattr(c, key))


# --------------------------------------------------------------------- closed-loop CTRL


def closed_loop_scenarios(body: Body, params: SimParams, l_ref: np.ndarray,
                          theta_start: np.ndarray, *, move_keyframes: int,
                          settle_keyframes: int, f_min: float, seed: int,
                          backend: str = "mjx") -> simulate.Scenario:
  """Scenarios that start at rest at ``theta_start`` and are commanded to ``l_ref``.

  The arm starts balanced at ``theta_start`` ``(B, n_joints)`` with the exact-model
  commands of that posture (as after an earlier motion); the keyframed command then
  moves linearly to ``l_ref`` ``(B, n)`` over ``move_keyframes`` keyframes and holds it
  for ``settle_keyframes``. No external force. ``backend``: where the start postures'
  commands are computed (:func:`mjx_musc.model.scenarios.batch_posture_commands`).
  """
  batch = l_ref.shape[0]
  l_start, l0, _ = jax.device_get(scenarios.batch_posture_commands(
      body, params, np.asarray(theta_start), f_min, backend=backend))
  n_kf = move_keyframes + settle_keyframes
  w = np.minimum(1.0, (np.arange(n_kf) + 1) / max(move_keyframes, 1))[None, :, None]
  commands = (l_start[:, None, :] + w * (l_ref[:, None, :] - l_start[:, None, :])).astype(
      np.float32)
  return simulate.Scenario(
      qpos0=jax.vmap(lambda th: scenarios.full_qpos(body, th))(jnp.asarray(theta_start)),
      l0=jnp.asarray(l0), commands=jnp.asarray(commands),
      push=jax.vmap(lambda _: human.no_push())(jnp.arange(batch)),
      hand=jax.vmap(lambda _: human.no_hand(n_kf))(jnp.arange(batch)),
      key=jax.random.split(jax.random.PRNGKey(seed), batch),
      delta_l_e0=jnp.zeros_like(jnp.asarray(l0)))


def closed_loop_ctrl(model: mae.MAEModel | BodyModel, body: Body, params: SimParams,
                     nominal: SimParams, ctrl_cfg: MAECtrlConfig, *, seed: int,
                     controller: ControllerConfig | None = None, backend: str = "mjx"
                     ) -> tuple[dict[str, Any], list[dict[str, Any]], dict[str, np.ndarray]]:
  """Send CTRL's ``l_ref`` for random ``θ_ref`` to the simulated arm and let it settle.

  Args:
    model: the MAE whose ``h_l`` CTRL uses, or another body model (e.g. the exact body
      with the degraded elements, a floor for the online update; its own
      :class:`~mjx_musc.model.body_model.CtrlSettings` then give the solve's constants).
    body: the body.
    params: the simulated hardware (realism knobs, possibly degraded elements).
    nominal: nominal parameters (stiffness-control constants of CTRL and the
      exact-model commands of the start postures).
    ctrl_cfg: targets, solve constants, move and settle keyframes.
    seed: targets and start postures.
    controller: control and keyframe periods (default :class:`ControllerConfig`).
    backend: the rollouts' engine, ``"mjx"`` or ``"c"`` (:mod:`mjx_musc.sim.rollouts`).

  Returns:
    ``(summary, rows, arrays)``: the summary statistics (degrees, N, fractions), one
    row per target, and the arrays behind them (``theta_ref``, ``theta_start``,
    ``theta``, ``tension``, ``l_ref``, ``f_ref``, ``residual``, ``tau``).

  Raises:
    NonFiniteRolloutError: naming the scenarios whose rollout holds NaN/inf.
  """
  c = ctrl_cfg
  k_ref, k_start, k_noise = jax.random.split(jax.random.PRNGKey(seed), 3)
  theta_ref = scenarios.random_postures(k_ref, body, c.n_postures)
  theta_start = np.asarray(scenarios.random_postures(k_start, body, c.n_postures))
  if isinstance(model, BodyModel):
    sol = jax.device_get(model.ctrl(theta_ref))
  else:
    # Not through mae_body_model(...).ctrl, the chunked program the comparison runs: its
    # other batch shape moves this experiment's CTRL errors by up to 0.05° (float32
    # rounding, amplified in closed loop), and docs/runs/mae_online_cpu is this program's.
    sol = jax.device_get(mae.batch_ctrl(model, body, nominal, theta_ref, f_min=c.f_min,
                                        reg=c.reg, iterations=c.iterations))
  scen = closed_loop_scenarios(body, nominal, np.asarray(sol.l_ref), theta_start,
                               move_keyframes=c.move_keyframes,
                               settle_keyframes=c.settle_keyframes, f_min=c.f_min,
                               seed=int(jax.random.randint(k_noise, (), 0, 2**31 - 1)),
                               backend=backend)
  spec = simulate.rollout_spec(body, c.move_keyframes + c.settle_keyframes, controller)
  rec, timing = simulate_batch(body, params, scen, spec, backend=backend)
  simulate.check_finite(rec, context="the closed-loop CTRL rollout")
  theta_ref = np.asarray(theta_ref)
  theta = np.asarray(rec.theta)[:, -1]
  tension = np.asarray(rec.tension)[:, -1]
  err = np.rad2deg(np.abs(theta - theta_ref))  # (B, n_joints)
  err_mean = err.mean(axis=1)
  tau_n = np.linalg.norm(sol.tau, axis=1)
  res_rel = np.linalg.norm(sol.residual, axis=1) / np.maximum(tau_n, 1e-9)
  speed = np.rad2deg(np.abs(np.asarray(rec.qvel)[:, -1])).max(axis=1)
  pct = lambda x, q: float(np.percentile(x, q))
  summary = {
      "n_postures": int(c.n_postures),
      "theta_err_mean_deg": float(err_mean.mean()),
      "theta_err_median_deg": pct(err_mean, 50),
      "theta_err_p90_deg": pct(err_mean, 90),
      "theta_err_max_deg": float(err_mean.max()),
      "theta_err_worst_joint_mean_deg": float(err.max(axis=1).mean()),
      "theta_err_per_joint_mean_deg": {j: float(err[:, i].mean())
                                       for i, j in enumerate(body.spec.joint_names)},
      "theta_err_hist_deg": np.histogram(err_mean, bins=[0, 0.5, 1, 2, 3, 5, 10, 1e9])[0]
      .tolist(),
      "theta_err_hist_edges_deg": [0, 0.5, 1, 2, 3, 5, 10, "inf"],
      "f_ref_min_n": float(np.min(sol.f_ref)),
      "f_ref_all_ge_f_min": bool(np.all(sol.f_ref >= c.f_min - 1e-3)),
      "settled_tension_min_n": float(tension.min()),
      "settled_tension_ge_f_min_fraction": float(np.mean(tension.min(axis=1) >= c.f_min)),
      # Model error shows first as slack muscles: share of (target, muscle) below 1 N.
      "settled_slack_fraction": float(np.mean(tension < 1.0)),
      "torque_residual_mean_rel": float(res_rel.mean()),
      "torque_residual_p90_rel": pct(res_rel, 90),
      "final_joint_speed_max_dps": float(speed.max()),
      "rollout_compile_s": timing["compile_s"],
      "rollout_run_s": timing["run_s"],
  }
  rows = [{"target": b, "theta_err_mean_deg": float(err_mean[b]),
           "theta_err_max_deg": float(err[b].max()),
           "torque_residual_rel": float(res_rel[b]), "tau_norm_nm": float(tau_n[b]),
           "f_ref_min_n": float(sol.f_ref[b].min()), "f_ref_max_n": float(sol.f_ref[b].max()),
           "settled_tension_min_n": float(tension[b].min()),
           "final_joint_speed_dps": float(speed[b])}
          for b in range(c.n_postures)]
  arrays = {"theta_ref": theta_ref, "theta_start": theta_start, "theta": theta,
            "tension": tension, "l_ref": np.asarray(sol.l_ref),
            "f_ref": np.asarray(sol.f_ref), "residual": np.asarray(sol.residual),
            "tau": np.asarray(sol.tau), "theta_trajectory": np.asarray(rec.theta)}
  return summary, rows, arrays


def collect_rollouts(body: Body, params: SimParams, d: MAEDataConfig,
                     controller: ControllerConfig, *, n_scenarios: int, n_keyframes: int,
                     seed: int, progress: Progress, backend: str) -> datasets.Dataset:
  """:func:`mjx_musc.model.datasets.collect` with the motions of ``d`` (``experiment.data``),
  its chunks reported through ``progress``."""
  return datasets.collect(
      body, params, n_scenarios=n_scenarios, n_keyframes=n_keyframes, seed=seed,
      batch_size=d.batch_size, keyframes_per_target=d.keyframes_per_target,
      move_keyframes=d.move_keyframes, f_min_range=tuple(d.f_min_range),
      max_force=d.max_force, no_force_fraction=d.no_force_fraction, n_pushes=d.n_pushes,
      controller=controller, verbose=False, backend=backend,
      callback=lambda info: progress.say(
          f"      chunk {info['chunk']}/{info['n_chunks']}: {info['scenarios_done']} "
          f"rollouts, {info['samples']} samples, {info['elapsed_s']:.1f} s"))


# ----------------------------------------------------------------------- online update


@dataclasses.dataclass(frozen=True)
class ArmChange:
  """One change of the simulated arm: its key in ``metrics.json``, words, stiffness scales."""

  key: str
  what: str
  stiffness_scale: np.ndarray  # (n,)


def arm_changes(body: Body, o: MAEOnlineConfig) -> list[ArmChange]:
  """The configured changes: every element softer; one muscle's element softer.

  Raises:
    ConfigError: ``online.fault_muscle`` is not a muscle of the body.
  """
  n = body.n_muscles
  changes = [ArmChange("uniform", f"every elastic element {o.elastic_degradation:.0%} softer",
                       np.full(n, 1.0 - o.elastic_degradation, np.float32))]
  if o.fault_muscle is not None:
    names = list(body.spec.muscle_names)
    if o.fault_muscle not in names:
      raise unknown_name("experiment.online.fault_muscle", "muscle", o.fault_muscle, names)
    scale = np.ones(n, np.float32)
    scale[names.index(o.fault_muscle)] = 1.0 - o.fault_softening
    changes.append(ArmChange("single_muscle",
                             f"{o.fault_muscle}'s elastic element {o.fault_softening:.0%} softer",
                             scale))
  return changes


def _with_scale(p: SimParams, scale: np.ndarray) -> SimParams:
  return p.replace(muscle=p.muscle.replace(stiffness_scale=jnp.asarray(scale, jnp.float32)))


def _lengths_and_moment_arms_of(h_l: body_model.HL, theta: Array, f: Array
                                ) -> tuple[Array, Array]:
  """``h_l`` and ``G`` at ``(θ, f)`` ``(P, ·)``."""
  return h_l(theta, f), jax.vmap(lambda t, ff: body_model.muscle_jacobian(h_l, t, ff))(theta, f)


@jax.jit
def _mae_lengths_and_moment_arms(model: mae.MAEModel, theta: Array, f: Array
                                 ) -> tuple[Array, Array]:
  """The MAE's ``h_l`` and ``G`` (its weights traced: one program per MAE structure)."""
  return _lengths_and_moment_arms_of(mae.h_l(model), theta, f)


@jax.jit
def _exact_lengths_and_moment_arms(body: Body, truth: SimParams, theta: Array, f: Array
                                   ) -> tuple[Array, Array]:
  """``truth``'s exact static relation's ``h_l`` and ``G``: a program of its own, so the MJX
  geometry compiles once per run, not once per MAE structure."""
  return _lengths_and_moment_arms_of(body_model.analytic_h_l(body, truth), theta, f)


def ctrl_point_errors(model: mae.MAEModel, body: Body, truth: SimParams,
                      arrays: Mapping[str, np.ndarray]) -> dict[str, float]:
  """``h_l``'s and ``G``'s errors at CTRL's own ``(θ_ref, f_ref)`` against the exact static
  relation of ``truth`` (``l = L(θ) − g⁻¹(f)`` with its elastic elements): mean over
  targets and muscles of ``|h_l − l|`` in mm, and mean over targets of
  ``‖G − G_true‖_F / ‖G_true‖_F``."""
  theta, f = jnp.asarray(arrays["theta_ref"]), jnp.asarray(arrays["f_ref"])
  l, g = (np.asarray(x) for x in _mae_lengths_and_moment_arms(model, theta, f))
  l_true, g_true = (np.asarray(x) for x in _exact_lengths_and_moment_arms(body, truth, theta, f))
  hl_err = np.abs(l - l_true)
  rel = np.linalg.norm(g - g_true, axis=(1, 2)) / np.linalg.norm(g_true, axis=(1, 2))
  return {"h_l_at_ctrl_mm": float(1e3 * hl_err.mean()),
          "h_l_at_ctrl_p90_mm": float(1e3 * np.percentile(hl_err, 90)),
          "G_rel_error_at_ctrl": float(rel.mean()),
          "f_ref_mean_n": float(np.mean(arrays["f_ref"]))}


def _measure(model: mae.MAEModel, body: Body, changed: SimParams, truth: SimParams,
             nominal: SimParams, ctrl_cfg: MAECtrlConfig, test: datasets.Dataset,
             nominal_test: datasets.Dataset, *, seed: int, controller: ControllerConfig,
             backend: str) -> dict[str, Any]:
  """Everything measured of one MAE on one changed arm (module docstring)."""
  summary, rows, arrays = closed_loop_ctrl(model, body, changed, nominal, ctrl_cfg, seed=seed,
                                           controller=controller, backend=backend)
  ev, ev_nominal = mae.evaluate(model, test), mae.evaluate(model, nominal_test)
  return {"per_target_deg": np.asarray([r["theta_err_mean_deg"] for r in rows]),
          "ctrl_deg": summary["theta_err_mean_deg"],
          "ctrl_median_deg": summary["theta_err_median_deg"],
          "ctrl_p90_deg": summary["theta_err_p90_deg"],
          "settled_slack_fraction": summary["settled_slack_fraction"],
          **ctrl_point_errors(model, body, truth, arrays),
          "est_deg": ev["est_mean_deg"], "h_l_mm": ev["h_l_mean_mm"], "h_f_n": ev["h_f_mean_N"],
          "est_nominal_deg": ev_nominal["est_mean_deg"],
          "h_l_nominal_mm": ev_nominal["h_l_mean_mm"]}


def gap_closed(nominal: np.ndarray, before: np.ndarray, after: np.ndarray, *,
               n_resamples: int = 2000, seed: int = 0) -> dict[str, float | None]:
  """Share of the CTRL gap to the nominal arm that an update closes,
  ``(mean before − mean after) / (mean before − mean nominal)``, with a bootstrap 95 % CI
  over targets (the three on the same targets, resampled together); ``None`` where the
  change opened no gap."""
  gap = float(before.mean() - nominal.mean())
  if gap <= 0:
    return {"fraction": None, "ci95_lo": None, "ci95_hi": None}
  idx = np.random.default_rng(seed).integers(0, before.size, (n_resamples, before.size))
  num = before[idx].mean(1) - after[idx].mean(1)
  den = before[idx].mean(1) - nominal[idx].mean(1)
  ok = den > 0
  lo, hi = np.percentile(num[ok] / den[ok], [2.5, 97.5])
  return {"fraction": float((before.mean() - after.mean()) / gap), "ci95_lo": float(lo),
          "ci95_hi": float(hi)}


def _csv_row(change: str, method: str, point: Mapping[str, Any]) -> dict[str, Any]:
  """One row of ``online_curve.csv`` (the same columns for every row)."""
  gap = point.get("gap_closed") or {}
  return {"change": change, "method": method,
          **{k: v for k, v in point.items() if k != "gap_closed"},
          "gap_closed_fraction": gap.get("fraction"), "gap_closed_ci95_lo": gap.get("ci95_lo"),
          "gap_closed_ci95_hi": gap.get("ci95_hi")}


def update_mae(model: mae.MAEModel, method: str, new: datasets.Dataset,
               replay: datasets.Dataset, o: MAEOnlineConfig, *, seed: int, f_max: float
               ) -> tuple[mae.MAEModel, dict[str, Any]]:
  """One online update of ``model`` from ``new`` samples of the changed arm (``method`` of
  :data:`~mjx_musc.model.mae_training.ONLINE_METHODS`; ``f_max``: the last knot of ``a(f)``,
  the motors' tension limit, so every correction has the same shape); ``(updated, info)``."""
  if method == "elastic":
    return mae_training.fit_elastic_correction(model, new, knot_spacing=o.knot_spacing,
                                               f_max=f_max, smoothness=o.smoothness)
  updated, history = mae_training.online_update(
      model, new, replay, steps=o.steps, replay_fraction=o.replay_fraction,
      learning_rate=None, seed=seed, log_every=max(1, min(100, o.steps)))
  return updated, {"history": history}


def online_stage(run: RunDir, body: Body, model: mae.MAEModel, o: MAEOnlineConfig, *,
                 data: MAEDataConfig, ctrl_cfg: MAECtrlConfig, params: SimParams,
                 nominal: SimParams, replay: datasets.Dataset, nominal_test: datasets.Dataset,
                 seed: int, controller: ControllerConfig,
                 progress: Progress, backend: str) -> dict[str, Any]:
  """The online stage (module docstring); its ``metrics.json`` part.

  Writes ``data_online_<change>_{update,test}.npz``, ``online_curve.csv`` (one row per
  change, method and amount of update data, ``n_rollouts = 0`` before the update),
  ``online_curve.png`` and ``checkpoint_online/`` (the headline method on every element's
  change, all the update rollouts).

  The closed-loop targets are drawn with ``seed + 4`` for the nominal arm, every changed arm
  and every update alike (the ``ctrl`` stage's own targets use ``seed + 2``).

  Returns:
    ``online``: per change (``changes.<key>``) the rows above, the exact floor, the gap
    closed; at the top the uniform change's headline numbers (``ctrl_nominal_deg``,
    ``ctrl_degraded_before_deg``, ``ctrl_degraded_after_deg``, ``est_nominal_before_deg``,
    ``est_nominal_after_deg``, ``curve``).
  """
  head = o.methods[0]
  f_max = float(np.max(np.asarray(params.muscle.motor_tension_limit)))
  # The nominal arm's CTRL error on the same targets as every changed arm's (paired).
  ctrl_nominal, nominal_rows, _ = closed_loop_ctrl(
      model, body, params, nominal, ctrl_cfg, seed=seed + 4, controller=controller,
      backend=backend)
  ctrl_nominal_deg = ctrl_nominal["theta_err_mean_deg"]
  nominal_targets = np.asarray([r["theta_err_mean_deg"] for r in nominal_rows])
  out: dict[str, Any] = {"methods": list(o.methods), "ctrl_nominal_deg": ctrl_nominal_deg,
                         "n_update_rollouts": list(o.curve), "changes": {}}
  rows: list[dict[str, Any]] = []
  common = dict(ctrl_cfg=ctrl_cfg, nominal_test=nominal_test, seed=seed + 4,
                controller=controller, backend=backend)
  for c, change in enumerate(arm_changes(body, o)):
    # The elements change whatever the realism switch says (off, the knob is ignored).
    changed, truth = _with_scale(params, change.stiffness_scale), _with_scale(
        nominal, change.stiffness_scale)
    progress.say(f"      {change.what}: collecting {o.n_scenarios} rollouts")
    new = collect_rollouts(body, changed, data, controller, n_scenarios=o.n_scenarios,
                           n_keyframes=o.n_keyframes, seed=seed + 3 + 100 * c,
                           progress=progress, backend=backend)
    update_ds, test_ds = datasets.split(new, (0.5, 0.5), seed=seed + 3)
    datasets.save_dataset(run.file(f"data_online_{change.key}_update.npz"), update_ds)
    datasets.save_dataset(run.file(f"data_online_{change.key}_test.npz"), test_ds)
    measure = lambda m: _measure(m, body, changed, truth, nominal, test=test_ds, **common)
    exact = body_model.exact_body_model(body, truth, f_min=ctrl_cfg.f_min, reg=ctrl_cfg.reg,
                                        iterations=ctrl_cfg.iterations)
    floor, _, _ = closed_loop_ctrl(exact, body, changed, nominal, ctrl_cfg, seed=seed + 4,
                                   controller=controller, backend=backend)
    before = measure(model)
    per_target = {"before": before.pop("per_target_deg")}
    rows.append(_csv_row(change.key, "none", {"n_rollouts": 0, "n_samples": 0, **before}))
    ids = np.unique(update_ds.scenario)
    curve, beside = [], {}
    for n in o.curve:
      sub = update_ds.subset(np.isin(update_ds.scenario, ids[:n]))
      updated, _ = update_mae(model, head, sub, replay, o, seed=seed + 5, f_max=f_max)
      point = {"n_rollouts": int(n), "n_samples": len(sub), **measure(updated)}
      per_target[n] = point.pop("per_target_deg")
      point["gap_closed"] = gap_closed(nominal_targets, per_target["before"], per_target[n])
      curve.append(point)
      rows.append(_csv_row(change.key, head, point))
      progress.say(f"      {head}, {n} rollouts: CTRL {point['ctrl_deg']:.2f}°, EST "
                   f"{point['est_deg']:.2f}° (nominal arm {point['est_nominal_deg']:.2f}°)")
    if change.key == "uniform":
      mae.save_mae(run.file("checkpoint_online"), updated)
    for method in o.methods[1:]:
      other, _ = update_mae(model, method, sub, replay, o, seed=seed + 5, f_max=f_max)
      beside[method] = {"n_rollouts": int(o.curve[-1]), "n_samples": len(sub), **measure(other)}
      beside[method]["gap_closed"] = gap_closed(nominal_targets, per_target["before"],
                                                beside[method].pop("per_target_deg"))
      rows.append(_csv_row(change.key, method, beside[method]))
      progress.say(f"      {method}, {o.curve[-1]} rollouts: CTRL "
                   f"{beside[method]['ctrl_deg']:.2f}°")
    after = curve[-1]
    gap = before["ctrl_deg"] - ctrl_nominal_deg
    out["changes"][change.key] = {
        "what": change.what, "stiffness_scale": change.stiffness_scale.tolist(),
        "n_update_samples": len(update_ds), "n_test_samples": len(test_ds),
        "ctrl_exact_changed_body_deg": floor["theta_err_mean_deg"],
        "ctrl_before_over_nominal": before["ctrl_deg"] / ctrl_nominal_deg,
        "gap_closed_fraction": ((before["ctrl_deg"] - after["ctrl_deg"]) / gap if gap > 0
                                else None),
        "gap_closed": after["gap_closed"],
        "before": before, "curve": curve, "other_methods": beside}
  u = out["changes"]["uniform"]
  out.update({"method": head, "elastic_degradation": o.elastic_degradation,
              "ctrl_degraded_before_deg": u["before"]["ctrl_deg"],
              "ctrl_degraded_after_deg": u["curve"][-1]["ctrl_deg"],
              "ctrl_degraded_target_deg": ctrl_nominal_deg + 0.3 * (
                  u["before"]["ctrl_deg"] - ctrl_nominal_deg),
              "est_nominal_before_deg": u["before"]["est_nominal_deg"],
              "est_nominal_after_deg": u["curve"][-1]["est_nominal_deg"],
              "curve": [{k: p[k] for k in ("n_rollouts", "ctrl_deg", "est_deg", "h_l_mm",
                                           "est_nominal_deg")} for p in u["curve"]]})
  run.write_csv("online_curve.csv", rows)
  plotting.save_figure(online_figure(out), run.file("online_curve.png"))
  return out


def online_figure(online: Mapping[str, Any]) -> Figure:
  """Closed-loop CTRL and EST on each changed arm against the amount of update data."""
  changes = online["changes"]
  fig = Figure(figsize=(5.2 * len(changes), 3.6), layout="constrained")
  axes = np.atleast_1d(fig.subplots(1, len(changes)))
  for ax, ch in zip(axes, changes.values(), strict=True):
    n = [0] + [p["n_rollouts"] for p in ch["curve"]]
    ctrl = [ch["before"]["ctrl_deg"]] + [p["ctrl_deg"] for p in ch["curve"]]
    est = [ch["before"]["est_deg"]] + [p["est_deg"] for p in ch["curve"]]
    est_nom = [ch["before"]["est_nominal_deg"]] + [p["est_nominal_deg"] for p in ch["curve"]]
    ax.plot(n, ctrl, marker="o", label=f"CTRL, changed arm ({online['method']})")
    ax.plot(n, est, marker="s", label="EST, changed arm")
    ax.plot(n, est_nom, marker="^", label="EST, nominal arm")
    ax.axhline(online["ctrl_nominal_deg"], color="k", lw=1, ls=":", label="CTRL, nominal arm")
    ax.axhline(ch["ctrl_exact_changed_body_deg"], color="C3", lw=1, ls="--",
               label="CTRL, exact changed body")
    for method, p in ch["other_methods"].items():
      ax.plot([p["n_rollouts"]], [p["ctrl_deg"]], marker="x", ls="none", ms=9,
              label=f"CTRL, {method}")
    ax.set_xlabel("update rollouts of the changed arm")
    ax.set_ylabel("mean error (deg)")
    ax.set_title(ch["what"], fontsize="medium")
    ax.grid(alpha=0.3)
  axes[0].legend(fontsize="x-small")
  return fig
