"""The MAE experiment: collect data, train the Musculoskeletal AutoEncoder, check EST and CTRL.

:func:`run_mae` is what ``mjx-musc experiment=mae`` runs (a plain library function;
from a notebook: ``run_mae(load_config(["experiment=mae"]))``). Stages, each printed
with its wall time:

1. load the body and the parameters of the simulated hardware (realism knobs as
   configured — the documented defaults unless overridden);
2. collect ``(θ, f, l)`` from batched rollouts of random keyframed motions with pushes
   and rest phases (:func:`mjx_musc.model.datasets.collect`), split by rollout into
   train/val/test, saved as ``data_{train,val,test}.npz``;
3. train the MAE (:func:`mjx_musc.model.mae_training.train`) on the training rollouts plus
   ``data.analytic_samples`` samples of the nominal geometric model (the paper's
   initial MAE); loss curves ``loss_curves.{csv,png}``, checkpoint ``checkpoint/``;
4. EST/``h_l``/``h_f`` errors on the held-out test rollouts (``metrics.json`` ``test``);
5. CTRL in closed loop: for ``ctrl.n_postures`` random reachable ``θ_ref`` the MAE's
   commands ``l_ref`` (:func:`mjx_musc.model.mae.batch_ctrl`) are sent to the simulated arm,
   which starts at rest at another random posture, moves over ``ctrl.move_keyframes``
   and settles for ``ctrl.settle_keyframes``; ``|θ − θ_ref|`` at the end, the tensions,
   and the solve's torque residual ``|τ + Gᵀf_ref| / |τ|`` (``ctrl.csv``, ``ctrl.png``);
6. online update (``online.enabled``; :func:`mjx_musc.runners.mae_online.online_stage`): the
   simulated arm changes (every elastic element softer; one muscle's element softer),
   half of the changed arm's rollouts update the MAE (``online.methods``), the other half
   and the closed-loop CTRL check measure it before and after, against the amount of
   update data (``online_curve.{csv,png}``, ``checkpoint_online/``).

Every number in ``metrics.json`` is measured in this run; nothing is asserted. A NaN
in any rollout stops the run naming the scenarios (the run directory is marked
``FAILED``).

The experiment's config (:class:`MAERunConfig`, ``configs/experiment/mae.yaml``) and its
range checks (:func:`validate_mae`) are here, beside the runner; the closed-loop CTRL check's
group (``experiment.ctrl``, :class:`~mjx_musc.runners.mae_online.MAECtrlConfig`) is beside
:func:`~mjx_musc.runners.mae_online.closed_loop_ctrl`. The other groups sit
beside their components: ``experiment.data`` (:class:`~mjx_musc.model.datasets.MAEDataConfig`,
:func:`~mjx_musc.model.datasets.check_mae_data`), ``experiment.network``
(:class:`~mjx_musc.model.mae.MAEConfig`, :func:`~mjx_musc.model.mae.check_mae_config`),
``experiment.online`` (:class:`~mjx_musc.model.mae_training.MAEOnlineConfig`,
:func:`~mjx_musc.model.mae_training.check_online`). The comparison and the task experiments
reuse :func:`train_body_model` when they train their MAE.
"""

from __future__ import annotations

import dataclasses
import pathlib
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal

import numpy as np
from matplotlib.figure import Figure

from mjx_musc.model import datasets, mae, mae_training
from mjx_musc.model.datasets import MAEDataConfig, check_mae_data
from mjx_musc.model.mae import MAEConfig
from mjx_musc.model.mae_training import MAEOnlineConfig
from mjx_musc.report import plotting, sanity
from mjx_musc.runners.lifecycle import Progress, RunConfigBase, check_common, start_run
from mjx_musc.runners.mae_online import (MAECtrlConfig, arm_changes, check_closed_loop,
                                         closed_loop_ctrl, collect_rollouts, online_stage)
from mjx_musc.runs import RunDir
from mjx_musc.schema import check_nonneg
from mjx_musc.sim.body import Body, load_body
from mjx_musc.sim.params import ControllerConfig, RealismConfig, SimParams, sim_params

#: The stages of training a body model (:func:`train_body_model`), in every run that does.
TRAIN_STAGES = ("collect", "train", "evaluate")

# --------------------------------------------------------------------------- config


@dataclasses.dataclass
class MAEExperimentConfig:
  """Collect data, train the Musculoskeletal AutoEncoder, check EST and CTRL.

  Attributes:
    kind: ``mae``.
    name: experiment name (run directories ``<run.root>/<name>/<timestamp>``).
    seed: PRNG seed of data, splits and the closed-loop targets.
    data: training data.
    network: MAE size and training hyperparameters.
    ctrl: closed-loop CTRL check.
    online: online update after elastic degradation.
    n_plot: closed-loop scenarios drawn in the figures.
  """

  kind: Literal["mae"] = "mae"
  name: str = "mae"
  seed: int = 0
  data: MAEDataConfig = dataclasses.field(default_factory=MAEDataConfig)
  network: MAEConfig = dataclasses.field(default_factory=MAEConfig)
  ctrl: MAECtrlConfig = dataclasses.field(default_factory=MAECtrlConfig)
  online: MAEOnlineConfig = dataclasses.field(default_factory=MAEOnlineConfig)
  n_plot: int = 4


@dataclasses.dataclass
class MAERunConfig(RunConfigBase):
  """Top-level config of the MAE run (``mjx-musc experiment=mae``)."""

  experiment: MAEExperimentConfig = dataclasses.field(default_factory=MAEExperimentConfig)


def validate_mae(cfg: MAERunConfig) -> MAERunConfig:
  """Range checks of the MAE run config that need no model; returns ``cfg``.

  Raises:
    ConfigError: naming the field.
  """
  check_common(cfg)
  e = cfg.experiment
  check_mae_data(e.data, "experiment.data")
  mae.check_mae_config(e.network, "experiment.network")
  check_closed_loop(e.ctrl, "experiment.ctrl")
  mae_training.check_online(e.online, "experiment.online")
  check_nonneg("experiment.n_plot", e.n_plot)
  return cfg


def mae_stages(cfg: MAERunConfig) -> list[str]:
  """The MAE experiment's stages, in order."""
  return ["load", *TRAIN_STAGES, "ctrl"] + (["online"] if cfg.experiment.online.enabled else [])


def _banner(cfg: MAERunConfig, where: str) -> str:
  exp = cfg.experiment
  return (f"mjx-musc {exp.name}: MAE from {exp.data.n_scenarios} rollouts × "
          f"{exp.data.n_keyframes * cfg.controller.keyframe_period:g} s on {where}")


# ------------------------------------------------------------------------------ figures


def loss_curve_figure(history: Sequence[Mapping[str, float]], *, title: str = "MAE training"
                      ) -> Figure:
  """Training/validation loss (log scale) and validation EST / ``h_l`` errors per epoch."""
  fig = Figure(figsize=(10, 3.6), layout="constrained")
  ax_loss, ax_err = fig.subplots(1, 2)
  epoch = [r["epoch"] for r in history]
  ax_loss.semilogy(epoch, [r["train_loss"] for r in history], label="train")
  if "val_loss" in history[0]:
    ax_loss.semilogy(epoch, [r["val_loss"] for r in history], label="validation")
    for key in [k for k in history[0] if k.startswith("val_loss_")]:
      ax_loss.semilogy(epoch, [r[key] for r in history], lw=0.8, ls="--",
                       label=key.removeprefix("val_loss_"))
  ax_loss.set_xlabel("epoch")
  ax_loss.set_ylabel("loss (normalised MSE)")
  ax_loss.legend(fontsize="small")
  ax_loss.grid(alpha=0.3)
  if "val_est_deg" in history[0]:
    ax_err.plot(epoch, [r["val_est_deg"] for r in history], color="C0", label="EST (deg)")
    ax_err.set_ylabel("validation EST |θ_est − θ| (deg)", color="C0")
    ax_mm = ax_err.twinx()
    ax_mm.plot(epoch, [r["val_h_l_mm"] for r in history], color="C3", label="h_l (mm)")
    ax_mm.set_ylabel("validation |h_l − l| (mm)", color="C3")
    ax_err.set_yscale("log")
    ax_mm.set_yscale("log")
  ax_err.set_xlabel("epoch")
  ax_err.grid(alpha=0.3)
  fig.suptitle(title)
  return fig


def ctrl_figure(err_mean_deg: np.ndarray, residual_rel: np.ndarray, *, limit_deg: float = 3.0,
                title: str = "CTRL closed loop") -> Figure:
  """Histograms of the settled joint error per target and of the solve's residual."""
  fig = Figure(figsize=(10, 3.4), layout="constrained")
  ax_err, ax_res = fig.subplots(1, 2)
  ax_err.hist(err_mean_deg, bins=30, color="C0")
  ax_err.axvline(float(np.mean(err_mean_deg)), color="k", lw=1,
                 label=f"mean {np.mean(err_mean_deg):.2f}°")
  ax_err.axvline(limit_deg, color="C3", ls="--", lw=1, label=f"{limit_deg:g}°")
  ax_err.set_xlabel("mean |θ − θ_ref| over joints after settling (deg)")
  ax_err.set_ylabel("targets")
  ax_err.legend(fontsize="small")
  ax_res.hist(100 * residual_rel, bins=30, color="C2")
  ax_res.set_xlabel("torque residual |τ + Gᵀf| / |τ| (%)")
  ax_res.set_ylabel("targets")
  fig.suptitle(title)
  return fig


# ----------------------------------------------------------------------------- the run


def _analytic_training_samples(body: Body, n: int, seed: int) -> datasets.Dataset | None:
  """Samples of the nominal geometric model (no noise, no friction): the paper's initial
  MAE. Their scenario indices are offset past every rollout's."""
  if n <= 0:
    return None
  nominal = sim_params(body, realism=RealismConfig(enabled=False))
  ds = datasets.analytic_samples(body, nominal, n_samples=n, seed=seed)
  return dataclasses.replace(ds, scenario=ds.scenario + 2**30)


def _short(ev: Mapping[str, Any]) -> str:
  return (f"EST {ev['est_mean_deg']:.2f}° mean ({ev['est_p95_deg']:.2f}° p95), "
          f"h_l {ev['h_l_mean_mm']:.3f} mm, h_f {ev['h_f_mean_N']:.2f} N")


def train_body_model(run: RunDir, body: Body, params: SimParams, data: MAEDataConfig,
                     network: mae.MAEConfig, controller: ControllerConfig, *, seed: int,
                     progress: Progress, physics_check: str = "fail",
                     save_failed: Callable[[dict[str, Any]], Any] | None = None,
                     backend: str = "mjx"
                     ) -> tuple[mae.MAEModel, dict[str, Any], tuple[datasets.Dataset, ...]]:
  """Stages *collect*, *train* and *evaluate* of the MAE experiment, into ``run``.

  Collects rollouts of the simulated arm (``params``), splits them by rollout into
  ``data_{train,val,test}.npz``, trains the MAE on the training rollouts plus
  ``data.analytic_samples`` nominal-model samples (``checkpoint/``, ``loss_curves.*``)
  and measures EST / ``h_l`` / ``h_f`` on the test rollouts. The collected data's
  tensions go through the physics check (:mod:`mjx_musc.report.sanity`): with
  ``physics_check="fail"`` a failure raises :class:`~mjx_musc.errors.PhysicsSanityError`
  after ``save_failed`` wrote the metrics so far (the caller's ``metrics.json``; default:
  these metrics alone). The rollouts run on ``backend`` (:mod:`mjx_musc.sim.rollouts`).

  Returns:
    ``(model, metrics, (train, val, test))`` with ``metrics`` keys ``data``,
    ``physics_check``, ``training``, ``test``.
  """
  metrics: dict[str, Any] = {}
  with progress.stage("collect", f"collecting {data.n_scenarios} rollouts") as st:
    ds = collect_rollouts(body, params, data, controller, n_scenarios=data.n_scenarios,
                  n_keyframes=data.n_keyframes, seed=seed, progress=progress,
                  backend=backend)
    train_ds, val_ds, test_ds = datasets.split(ds, tuple(data.split), seed=seed)
    for name, part in (("train", train_ds), ("val", val_ds), ("test", test_ds)):
      datasets.save_dataset(run.file(f"data_{name}.npz"), part)
    metrics["data"] = {
        "n_samples": len(ds), "rejected_scenarios": ds.metadata["rejected_scenarios"],
        "collect_s": ds.metadata["collect_s"],
        "split_samples": {"train": len(train_ds), "val": len(val_ds), "test": len(test_ds)},
        "split_scenarios": {"train": int(train_ds.scenarios.size),
                            "val": int(val_ds.scenarios.size),
                            "test": int(test_ds.scenarios.size)},
        "realism": ds.metadata["realism"]}
    st.note = (f"{len(ds)} samples; train/val/test {len(train_ds)}/{len(val_ds)}/"
               f"{len(test_ds)}; data_*.npz")
    # No posture targets here (the data's postures are what the MAE learns): tensions only.
    sanity.record_sanity(
        [sanity.physics_sanity(ds.f, body.unit["motor_tension_limit"], what="MAE data")],
        metrics=metrics, say=progress.say, mjcf=body.config.mjcf, fail=physics_check == "fail",
        save=save_failed or (lambda m: run.write_json("metrics.json", m)))

  analytic = _analytic_training_samples(body, data.analytic_samples, seed + 1)
  fit_ds = train_ds if analytic is None else datasets.concatenate([train_ds, analytic])
  with progress.stage("train", f"training the MAE on {len(fit_ds)} samples "
                      f"({network.epochs} epochs)") as st:
    t0 = time.perf_counter()
    model, history = mae_training.train(fit_ds, val_ds if len(val_ds) else None, network)
    train_s = time.perf_counter() - t0
    mae.save_mae(run.file("checkpoint"), model)
    run.write_csv("loss_curves.csv", history)
    plotting.save_figure(loss_curve_figure(history), run.file("loss_curves.png"))
    metrics["training"] = {"train_s": train_s, "epochs": len(history),
                           "n_samples": len(fit_ds),
                           "n_analytic_samples": 0 if analytic is None else len(analytic),
                           "final": history[-1]}
    st.note = f"{train_s:.1f} s; checkpoint/, loss_curves.csv, loss_curves.png"

  with progress.stage("evaluate", f"EST and h_l on {len(test_ds)} test samples") as st:
    metrics["test"] = mae.evaluate(model, test_ds)
    st.note = _short(metrics["test"])
  return model, metrics, (train_ds, val_ds, test_ds)


def run_mae(cfg: MAERunConfig | Mapping[str, Any], *,
            overrides: Sequence[str] | None = None, verbose: bool = True) -> pathlib.Path:
  """Run the MAE experiment (module docstring) and write a complete run directory.

  Args:
    cfg: an :class:`MAERunConfig`, or a dict / composed Hydra config.
    overrides: the command-line overrides, recorded in ``overrides.yaml``.
    verbose: print progress and the headline metrics.

  Returns:
    The run directory (holding ``COMPLETE``; with ``run.resume=true``, the same run
    found complete there, skipped: :func:`mjx_musc.runs.completed_run`).

  Raises:
    ConfigError: bad config (before any directory is made) or unusable ``run.dir``.
    NonFiniteRolloutError: NaN/inf in a rollout; the run directory is marked ``FAILED``.
  """
  started = start_run(cfg, schema=MAERunConfig, validate=validate_mae, stages=mae_stages,
                      banner=_banner, overrides=overrides, verbose=verbose)
  if isinstance(started, pathlib.Path):
    return started  # run.resume=true and this run is complete already
  cfg, progress, backend = started.cfg, started.progress, started.backend
  exp = cfg.experiment
  with progress.stage("load", "loading body and parameters") as st:
    body = load_body(cfg.body)
    params = sim_params(body, cfg.controller, cfg.realism)
    st.note = f"{cfg.body.mjcf}: {body.n_muscles} muscles, {len(body.spec.joint_names)} joints"
    if exp.online.enabled:
      arm_changes(body, exp.online)  # a fault muscle the body lacks: fail before any work

  metrics: dict[str, Any] = {"experiment": exp.name, "backend": started.platform,
                             "device": started.device, "rollout_backend": backend}
  with started.run_dir() as run:
    model, trained, (train_ds, _, test_ds) = train_body_model(
        run, body, params, exp.data, exp.network, cfg.controller, seed=exp.seed,
        progress=progress, physics_check=cfg.run.physics_check,
        save_failed=lambda m: run.write_json("metrics.json", {**metrics, **m}), backend=backend)
    metrics.update(trained)

    nominal = sim_params(body, cfg.controller, RealismConfig(enabled=False))
    with progress.stage("ctrl", f"CTRL closed loop on {exp.ctrl.n_postures} targets") as st:
      summary, rows, arrays = closed_loop_ctrl(model, body, params, nominal, exp.ctrl,
                                               seed=exp.seed + 2, controller=cfg.controller,
                                               backend=backend)
      metrics["ctrl"] = summary
      run.write_csv("ctrl.csv", rows)
      run.save_npz("ctrl.npz", arrays)
      err = np.asarray([r["theta_err_mean_deg"] for r in rows])
      res = np.asarray([r["torque_residual_rel"] for r in rows])
      plotting.save_figure(ctrl_figure(err, res), run.file("ctrl.png"))
      n_plot = min(exp.n_plot, exp.ctrl.n_postures)
      if n_plot:
        t_axis = cfg.controller.keyframe_period * (1 + np.arange(
            arrays["theta_trajectory"].shape[1]))
        plotting.save_figure(plotting.plot_joint_angles(
            t_axis, arrays["theta_trajectory"], body.spec.joint_names,
            theta_ref=arrays["theta_ref"], which=range(n_plot)),
            run.file("ctrl_joint_angles.png"))
      st.note = (f"|θ − θ_ref| {summary['theta_err_mean_deg']:.2f}° mean "
                 f"({summary['theta_err_p90_deg']:.2f}° p90), residual "
                 f"{100 * summary['torque_residual_mean_rel']:.2f} % of |τ|")

    if exp.online.enabled:
      o = exp.online
      with progress.stage("online", f"online update ({o.methods[0]}) after the arm changes"
                          ) as st:
        on = metrics["online"] = online_stage(
            run, body, model, o, data=exp.data, ctrl_cfg=exp.ctrl, params=params,
            nominal=nominal, replay=train_ds, nominal_test=test_ds, seed=exp.seed,
            controller=cfg.controller, progress=progress, backend=backend)
        st.note = (f"every element {o.elastic_degradation:.0%} softer: CTRL "
                   f"{on['ctrl_degraded_before_deg']:.2f}° → {on['ctrl_degraded_after_deg']:.2f}° "
                   f"(nominal arm {on['ctrl_nominal_deg']:.2f}°), nominal-arm EST "
                   f"{on['est_nominal_before_deg']:.2f}° → {on['est_nominal_after_deg']:.2f}°")

    started.write_metrics(run, metrics)

  if verbose:
    t, c = metrics["test"], metrics["ctrl"]
    print()
    print(f"EST on {t['n_samples']} test samples ({t['n_scenarios']} rollouts): "
          f"{t['est_mean_deg']:.2f}° mean, {t['est_p95_deg']:.2f}° p95")
    print(f"h_l: {t['h_l_mean_mm']:.3f} mm mean, {t['h_l_p95_mm']:.3f} mm p95; "
          f"h_f: {t['h_f_mean_N']:.2f} N mean")
    print(f"CTRL closed loop ({c['n_postures']} targets): |θ − θ_ref| "
          f"{c['theta_err_mean_deg']:.2f}° mean, {c['theta_err_median_deg']:.2f}° median, "
          f"{c['theta_err_max_deg']:.2f}° max; f_ref ≥ f_min: {c['f_ref_all_ge_f_min']}; "
          f"torque residual {100 * c['torque_residual_mean_rel']:.2f} % of |τ|")
    print(f"training {metrics['training']['train_s']:.1f} s; done in "
          f"{metrics['total_s']:.1f} s: {run.path}")
  return run.path
