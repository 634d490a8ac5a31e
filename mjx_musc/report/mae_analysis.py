"""The MAE of a saved run over the workspace, for ``notebooks/mae_diagnostics``.

:func:`load_run_mae` loads the MAE a run trained or used, with the run's body and hardware;
:func:`posture_grid` spans two joints (others fixed); :func:`static_samples` gives the exact
``(f, l)`` of the body holding each posture (exact-model CTRL,
:func:`mjx_musc.model.scenarios.batch_posture_commands`), and :func:`mae_errors` the errors of
EST ``h_θ(f, l)``, ``h_l(θ, f)`` and ``h_f(θ, l)`` on them (or on any data set, e.g. the run's
held-out rollouts); :func:`workspace_grid` and :func:`workspace_figure` make the heat maps,
:func:`error_by_joint_figure` the errors against each joint angle. Showing and saving the
figures: :func:`mjx_musc.report.analysis.show`, :func:`~mjx_musc.report.analysis.save_figures`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from matplotlib.figure import Figure
from omegaconf import DictConfig

from mjx_musc.errors import ConfigError
from mjx_musc.model import mae, scenarios
from mjx_musc.model.datasets import Dataset
from mjx_musc.report.analysis import load_run_config
from mjx_musc.schema import to_dataclass
from mjx_musc.sim.body import Body, BodyConfig, load_body
from mjx_musc.sim.params import ControllerConfig, RealismConfig, SimParams, sim_params


def _sim_configs(cfg: DictConfig) -> tuple[BodyConfig, ControllerConfig, RealismConfig]:
  """The typed sim-layer groups (``body``, ``controller``, ``realism``) of a run config."""
  return (to_dataclass(BodyConfig, cfg.body, "body"),
          to_dataclass(ControllerConfig, cfg.controller, "controller"),
          to_dataclass(RealismConfig, cfg.realism, "realism"))


def run_checkpoint(run_dir: str | os.PathLike) -> pathlib.Path:
  """The MAE checkpoint of a run: its own ``checkpoint/`` (trained there), else the one
  it loaded (``metrics.json``'s ``mae.checkpoint``), or the path itself if it is one.

  Raises:
    ConfigError: if the run used the exact body model (no MAE).
  """
  path = pathlib.Path(run_dir).expanduser().resolve()
  if (path / mae.CONFIG_FILE).is_file():
    return path
  if (path / "checkpoint" / mae.CONFIG_FILE).is_file():
    return path / "checkpoint"
  metrics = path / "metrics.json"
  if metrics.is_file():
    used = json.loads(metrics.read_text(encoding="utf-8")).get("mae", {}).get("checkpoint")
    if used:
      return pathlib.Path(used).expanduser()
  raise ConfigError(f"{path}: neither an MAE checkpoint nor a run with one (a run with "
                    "experiment.body_model=exact has none)")


@dataclasses.dataclass(frozen=True)
class RunMAE:
  """The MAE of a run and what it needs (:func:`load_run_mae`).

  Attributes:
    model: the MAE.
    checkpoint: where it was loaded from.
    body: the run's body (``config.body``).
    params: the run's simulated hardware, ``sim_params(body, controller, realism)``
      (elastic elements and load-cell bias as the MAE's training data saw them).
    config: the run's config (``None`` for a bare checkpoint: default body).
  """

  model: mae.MAEModel
  checkpoint: pathlib.Path
  body: Body
  params: SimParams
  config: Any


def load_run_mae(run_dir: str | os.PathLike) -> RunMAE:
  """Load a run's MAE (:func:`run_checkpoint`) with the run's body and hardware.

  ``run_dir`` may be a comparison, sweep or MAE run directory, or a checkpoint directory
  (then the default body and hardware).

  Raises:
    ConfigError: no checkpoint, or one of another body.
  """
  path = pathlib.Path(run_dir).expanduser().resolve()
  ckpt = run_checkpoint(path)
  cfg = load_run_config(path) if (path / "config.yaml").is_file() else None
  if cfg is not None:
    body_cfg, controller, realism = _sim_configs(cfg)
    body = load_body(body_cfg)
    params = sim_params(body, controller, realism)
  else:
    body = load_body(None)
    params = sim_params(body)
  return RunMAE(model=mae.load_mae(ckpt, body=body), checkpoint=ckpt, body=body,
                params=params, config=cfg)


def _joint(body: Body, joint: str | int) -> int:
  names = list(body.spec.joint_names)
  if isinstance(joint, str):
    if joint not in names:
      raise ValueError(f"unknown joint {joint!r}; the body's joints are {names}")
    return names.index(joint)
  if not 0 <= int(joint) < len(names):
    raise ValueError(f"joint index {joint} out of range 0..{len(names) - 1}")
  return int(joint)


def posture_grid(body: Body, joints: tuple[str | int, str | int], n: int | tuple[int, int] = 21,
                 at: Mapping[str | int, float] | None = None
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
  """Postures on a grid of two joints over the body's posture range, others fixed.

  Args:
    body: the body (its ``posture_low``/``posture_high`` range).
    joints: the two joints ``(x, y)`` (names or indices) that span the grid.
    n: grid points per joint (``(nx, ny)``, or one number for both).
    at: the other joints' values as fractions of their range (0: low, 1: high; the
      comparison's waypoint convention), by name or index; default 0.5 (mid-range).

  Returns:
    ``(thetas (ny·nx, J) rad, x (nx,) rad, y (ny,) rad)``; ``thetas`` row ``iy·nx + ix``
    has joint ``x`` at ``x[ix]`` and joint ``y`` at ``y[iy]`` (``reshape(ny, nx, J)``).
  """
  jx, jy = (_joint(body, j) for j in joints)
  if jx == jy:
    raise ValueError(f"posture_grid: two different joints, got {joints}")
  nx, ny = (n, n) if isinstance(n, int) else n
  if min(nx, ny) < 1:
    raise ValueError(f"posture_grid: n must be >= 1, got {n}")
  lo, hi = np.asarray(body.spec.posture_low), np.asarray(body.spec.posture_high)
  frac = np.full(lo.shape, 0.5)
  for j, v in (at or {}).items():
    frac[_joint(body, j)] = float(v)
  base = lo + frac * (hi - lo)
  x = np.linspace(lo[jx], hi[jx], nx)
  y = np.linspace(lo[jy], hi[jy], ny)
  thetas = np.broadcast_to(base, (ny, nx, lo.size)).copy()
  thetas[:, :, jx] = x[None, :]
  thetas[:, :, jy] = y[:, None]
  return thetas.reshape(ny * nx, lo.size).astype(np.float32), x, y


def static_samples(body: Body, params: SimParams, thetas: np.ndarray, *, f_min: float = 20.0,
                   backend: str = "mjx") -> Dataset:
  """The body holding each posture at rest, exactly: ``(θ, f, l)`` without simulating.

  For each ``θ`` the exact-model CTRL tensions ``f`` that balance gravity (co-contraction
  ``f ≥ f_min``) and the motor-side lengths at those tensions, ``l = L(θ) − g⁻¹(f)``
  (:func:`mjx_musc.model.scenarios.batch_posture_commands`: where stiffness control settles);
  ``f`` as the load cells read it (``params``' bias, no noise). A held posture, as in
  the MAE's training rollouts' rest phases, on any grid of postures.

  Args:
    body: the body.
    params: the simulated hardware (its elastic elements give ``g⁻¹``).
    thetas: ``(B, J)`` postures, rad.
    f_min: co-contraction level, N.
    backend: where the commands are computed, ``"mjx"`` or ``"c"`` (C MuJoCo and NumPy in
      float64, no XLA compile; :func:`mjx_musc.model.scenarios.batch_posture_commands`).

  Returns:
    A :class:`~mjx_musc.model.datasets.Dataset` of ``B`` samples (one scenario each), so
    :func:`mjx_musc.model.mae.evaluate` summarises the MAE on it.
  """
  thetas = np.asarray(thetas, np.float32)
  _, l0, f_ref = jax.device_get(scenarios.batch_posture_commands(body, params, thetas, f_min,
                                                                 backend=backend))
  f_meas = np.asarray(f_ref) + np.asarray(params.realism.sensor_bias)
  idx = np.arange(thetas.shape[0], dtype=np.int32)
  meta = {"source": "static exact-model CTRL (mjx_musc.report.mae_analysis.static_samples)",
          "backend": backend,
          "muscle_names": list(body.spec.muscle_names),
          "joint_names": list(body.spec.joint_names), "f_min": float(f_min)}
  return Dataset(theta=thetas, f=f_meas.astype(np.float32), l=np.asarray(l0, np.float32),
                 scenario=idx, keyframe=np.zeros_like(idx),
                 external_force=np.zeros((thetas.shape[0], 3), np.float32), metadata=meta)


@jax.jit
def _predict_all(model: mae.MAEModel, theta: jax.Array, f: jax.Array, l: jax.Array
                 ) -> tuple[jax.Array, jax.Array, jax.Array]:
  return (mae.h_theta(model)(f, l), mae.h_l(model)(theta, f), mae.h_f(model)(theta, l))


@dataclasses.dataclass(frozen=True)
class MAEErrors:
  """Per-sample errors of the MAE's derived functions (:func:`mae_errors`).

  Attributes:
    theta: ``(B, J)`` true postures, rad.
    est: ``(B, J)`` EST error ``|h_θ(f, l) − θ|``, deg.
    h_l: ``(B, n)`` ``|h_l(θ, f) − l|``, mm.
    h_f: ``(B, n)`` ``|h_f(θ, l) − f|``, N.
  """

  theta: np.ndarray
  est: np.ndarray
  h_l: np.ndarray
  h_f: np.ndarray

  @property
  def est_norm(self) -> np.ndarray:
    """``(B,)`` ``‖h_θ(f, l) − θ‖₂`` over joints, deg (as ``E`` measures postures)."""
    return np.linalg.norm(self.est, axis=-1)

  def summary(self) -> dict[str, float]:
    """Means and 95th percentiles (the units of :func:`mjx_musc.model.mae.evaluate`)."""
    pct = lambda x: float(np.percentile(x, 95))
    return {"n_samples": int(self.theta.shape[0]), "est_mean_deg": float(self.est.mean()),
            "est_p95_deg": pct(self.est), "est_norm_mean_deg": float(self.est_norm.mean()),
            "h_l_mean_mm": float(self.h_l.mean()), "h_l_p95_mm": pct(self.h_l),
            "h_f_mean_N": float(self.h_f.mean()), "h_f_p95_N": pct(self.h_f)}


def mae_errors(model: mae.MAEModel, data: Dataset) -> MAEErrors:
  """Errors of EST, ``h_l`` and ``h_f`` on every sample of ``data`` (its ``θ, f, l``)."""
  if data.n_joints != model.n_joints or data.n_muscles != model.n_muscles:
    raise ConfigError(f"mae_errors: data of {data.n_joints} joints / {data.n_muscles} "
                      f"muscles, the MAE has {model.n_joints} / {model.n_muscles}")
  th, l, f = jax.device_get(_predict_all(model, jnp.asarray(data.theta), jnp.asarray(data.f),
                                         jnp.asarray(data.l)))
  return MAEErrors(theta=np.asarray(data.theta),
                   est=np.rad2deg(np.abs(np.asarray(th) - data.theta)),
                   h_l=1e3 * np.abs(np.asarray(l) - data.l), h_f=np.abs(np.asarray(f) - data.f))


@dataclasses.dataclass(frozen=True)
class WorkspaceGrid:
  """The MAE's errors on a grid of two joints (:func:`workspace_grid`).

  Attributes:
    joints: ``(x, y)`` joint names.
    x: ``(nx,)`` joint ``x`` values, deg.
    y: ``(ny,)`` joint ``y`` values, deg.
    data: the ``ny·nx`` exact samples (:func:`static_samples`).
    errors: their errors (:func:`mae_errors`).
    at: every joint's fixed value, fraction of its range (``x`` and ``y``: NaN).
  """

  joints: tuple[str, str]
  x: np.ndarray
  y: np.ndarray
  data: Dataset
  errors: MAEErrors
  at: dict[str, float]

  def map(self, values: np.ndarray) -> np.ndarray:
    """Per-sample ``(ny·nx,)`` values as the grid ``(ny, nx)``."""
    return np.asarray(values).reshape(self.y.size, self.x.size)

  @property
  def est_map(self) -> np.ndarray:
    """``(ny, nx)`` ``‖h_θ(f, l) − θ‖₂``, deg."""
    return self.map(self.errors.est_norm)

  @property
  def h_l_map(self) -> np.ndarray:
    """``(ny, nx)`` mean over muscles of ``|h_l(θ, f) − l|``, mm."""
    return self.map(self.errors.h_l.mean(-1))

  @property
  def h_f_map(self) -> np.ndarray:
    """``(ny, nx)`` mean over muscles of ``|h_f(θ, l) − f|``, N."""
    return self.map(self.errors.h_f.mean(-1))


def workspace_grid(model: mae.MAEModel, body: Body, params: SimParams,
                   joints: tuple[str | int, str | int], n: int | tuple[int, int] = 21, *,
                   at: Mapping[str | int, float] | None = None, f_min: float = 20.0,
                   backend: str = "mjx") -> WorkspaceGrid:
  """The MAE's EST, ``h_l`` and ``h_f`` errors on a grid of two joints' posture range.

  The grid (:func:`posture_grid`) holds the other joints at ``at`` (fractions of their
  range; default mid-range); the truth at every posture is the body holding it at rest
  (:func:`static_samples`, its commands computed on ``backend``).
  """
  thetas, x, y = posture_grid(body, joints, n, at)
  data = static_samples(body, params, thetas, f_min=f_min, backend=backend)
  names = tuple(body.spec.joint_names[_joint(body, j)] for j in joints)
  frac = {name: float("nan") if name in names else 0.5 for name in body.spec.joint_names}
  for j, v in (at or {}).items():
    name = body.spec.joint_names[_joint(body, j)]
    if name not in names:
      frac[name] = float(v)
  return WorkspaceGrid(joints=(names[0], names[1]), x=np.rad2deg(x), y=np.rad2deg(y), data=data,
                       errors=mae_errors(model, data), at=frac)


def workspace_figure(grid: WorkspaceGrid, *, samples: np.ndarray | None = None,
                     title: str = "") -> Figure:
  """Heat maps of EST ``‖h_θ − θ‖`` (deg), mean ``|h_l − l|`` (mm) and mean ``|h_f − f|``
  (N) over the grid's two joints.

  ``samples`` ``(B, J)`` (rad; e.g. the MAE's training postures) are drawn as dots in the
  two joints' plane — where the network has seen data, whatever the other joints were.
  """
  fig = Figure(figsize=(14, 4.2), layout="constrained")
  axes = fig.subplots(1, 3)
  jx, jy = grid.joints
  names = list(grid.data.metadata.get("joint_names", []))
  extent = (grid.x[0], grid.x[-1], grid.y[0], grid.y[-1])
  panels = [(grid.est_map, "EST ‖h_θ(f, l) − θ‖ (deg)", "magma"),
            (grid.h_l_map, "mean |h_l(θ, f) − l| (mm)", "viridis"),
            (grid.h_f_map, "mean |h_f(θ, l) − f| (N)", "cividis")]
  for ax, (values, label, cmap) in zip(axes, panels):
    image = ax.imshow(values, origin="lower", aspect="auto", extent=extent, cmap=cmap,
                      interpolation="nearest")
    fig.colorbar(image, ax=ax, label=label)
    if samples is not None and names:
      s = np.rad2deg(np.asarray(samples))
      ax.plot(s[:, names.index(jx)], s[:, names.index(jy)], ".", color="w", ms=2, alpha=0.5)
      ax.set_xlim(extent[0], extent[1])
      ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel(f"{jx} (deg)")
    ax.set_ylabel(f"{jy} (deg)")
    ax.set_title(label, fontsize="medium")
  fixed = ", ".join(f"{k} {v:.2f}" for k, v in grid.at.items() if not math.isnan(v))
  fig.suptitle(title or f"MAE error over {jx} × {jy} (others at fractions of their range: "
               f"{fixed})", fontsize="medium")
  return fig


def error_by_joint_figure(errors: MAEErrors, joint_names: Sequence[str], *, bins: int = 10,
                          title: str = "EST error against each joint angle") -> Figure:
  """EST error ``‖h_θ − θ‖`` (deg) of every sample against each joint's angle: dots and
  the mean per angle bin (where in each joint's range the MAE is worse)."""
  nj = len(joint_names)
  fig = Figure(figsize=(3.2 * nj, 3.2), layout="constrained")
  axes = fig.subplots(1, nj, sharey=True, squeeze=False)[0]
  err = errors.est_norm
  deg = np.rad2deg(errors.theta)
  for j, ax in enumerate(axes):
    x = deg[:, j]
    ax.plot(x, err, ".", ms=2, alpha=0.4, color="C0")
    if x.max() > x.min():
      edges = np.linspace(x.min(), x.max(), bins + 1)
      which = np.clip(np.digitize(x, edges) - 1, 0, bins - 1)
      mean = np.array([err[which == b].mean() if np.any(which == b) else np.nan
                       for b in range(bins)])
      ax.plot(0.5 * (edges[1:] + edges[:-1]), mean, "-o", ms=3, color="C3", label="bin mean")
    ax.set_xlabel(f"{joint_names[j]} (deg)", fontsize="small")
    ax.grid(alpha=0.3)
  axes[0].set_ylabel("‖h_θ(f, l) − θ‖ (deg)")
  axes[0].legend(fontsize="small")
  fig.suptitle(title, fontsize="medium")
  return fig
