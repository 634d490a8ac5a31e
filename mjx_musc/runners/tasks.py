"""The task experiments' runner (``experiment=wiping`` / ``experiment=drawing``): load the
scene and plan (:func:`mjx_musc.protocol.tasks.load_task`), the body model, the variations,
one batch of original, teaching and reproductions per variation
(:func:`mjx_musc.protocol.tasks.teach_and_reproduce_task`), the metrics, tables, figures and
an optional video, in a run directory.

The experiment's config (:class:`TaskRunConfig`, ``configs/experiment/wiping.yaml`` and
``drawing.yaml``) and its range checks (:func:`validate_task`) are here; the scene's
groups (path, IK, guide, variations) are beside their code in
:mod:`mjx_musc.protocol.tasks`, the video's in :mod:`mjx_musc.report.render`.
"""

from __future__ import annotations

import dataclasses
import pathlib
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np

from mjx_musc.errors import ConfigError, NonFiniteRolloutError
from mjx_musc.model.body_model import CtrlSolveConfig, check_ctrl_solve
from mjx_musc.protocol.compensation import check_paper_references, get_methods
from mjx_musc.protocol.tasks import (GuideConfig, IKConfig, TaskPathConfig, TaskResult, TaskSetup,
                                     VariationConfig, Variations, check_guide, check_ik,
                                     check_path, check_variation, draw_variations, load_task,
                                     nonfinite_variations, task_metrics, teach_and_reproduce_task)
from mjx_musc.report import plotting, sanity
from mjx_musc.report.render import VideoConfig, check_video, task_video
from mjx_musc.report.sanity import physics_reports
from mjx_musc.report.tasks import (bars_figure, drawing_figure, format_task_table, paired_table,
                                   task_table, task_table_markdown, wiping_figure)
from mjx_musc.runners.body_models import (ComparisonMAEConfig, body_model_for, check_mae_source,
                                          trains_mae)
from mjx_musc.runners.lifecycle import RunConfigBase, check_common, start_run
from mjx_musc.runners.mae import TRAIN_STAGES
from mjx_musc.schema import check_positive
from mjx_musc.sim.body import without_contacts

# --------------------------------------------------------------------------- config


@dataclasses.dataclass
class TaskExperimentConfig:
  """A task experiment (paper §IV-C box wiping, §IV-D drawing; :mod:`mjx_musc.protocol.tasks`).

  Attributes:
    kind: ``wiping`` or ``drawing``.
    name: experiment name (run directories ``<run.root>/<name>/<timestamp>``).
    seed: PRNG seed of the variations, the load-cell noise (and the MAE's data).
    n_variations: random variations (object pose, guidance stiffness and depth, noise).
    methods: compensation methods (:data:`mjx_musc.protocol.compensation.METHODS`).
    masked_methods: methods also reproduced with ``masked_muscles`` left out of the
      compensation (rows ``<method>-mask``; the paper left two elbow muscles out).
    masked_muscles: the muscles those rows leave out.
    excluded_muscles: muscles left out of every method's compensation.
    limiter: the tension limiter during teaching (reproductions run with it off).
    f_max: the limiter's tension threshold for this task, N (``null``:
      ``controller.limiter.f_max``).
    body_model: ``mae`` or ``exact``.
    batch_size: rollouts per compiled call.
    object: the scene's mocap body the task works on (its pose varies).
    window: ``[start, end]`` s: the evaluated part of the motion (wiping: the vertical
      face's stroke; drawing: the drawing).
    contact_threshold: normal force above which the tool counts as in contact, N.
    plot_variation: the variation drawn in the single-variation figures.
    path: the tool path.
    ik: its inverse kinematics.
    guide: the teacher's guidance.
    variation: the random variations.
    video: rendered image sequences.
    ctrl: CTRL's tension solve.
    mae: the MAE (when ``body_model=mae``); trained on the body with contacts disabled.
  """

  kind: Literal["wiping", "drawing"] = "wiping"
  name: str = "wiping"
  seed: int = 0
  n_variations: int = 8
  methods: list[str] = dataclasses.field(default_factory=lambda: [
      "ALL", "W-HS", "W-ES", "W-HE", "W-H", "W-E", "W-S", "NONE", "THETA"])
  masked_methods: list[str] = dataclasses.field(default_factory=list)
  masked_muscles: list[str] = dataclasses.field(default_factory=list)
  excluded_muscles: list[str] = dataclasses.field(default_factory=list)
  limiter: bool = False
  f_max: float | None = None
  body_model: str = "mae"
  batch_size: int = 4096
  object: str = "box"
  window: list[float] = dataclasses.field(default_factory=lambda: [6.2, 10.0])
  contact_threshold: float = 0.5
  plot_variation: int = 0
  path: TaskPathConfig = dataclasses.field(default_factory=TaskPathConfig)
  ik: IKConfig = dataclasses.field(default_factory=IKConfig)
  guide: GuideConfig = dataclasses.field(default_factory=GuideConfig)
  variation: VariationConfig = dataclasses.field(default_factory=VariationConfig)
  video: VideoConfig = dataclasses.field(default_factory=VideoConfig)
  ctrl: CtrlSolveConfig = dataclasses.field(default_factory=CtrlSolveConfig)
  mae: ComparisonMAEConfig = dataclasses.field(default_factory=ComparisonMAEConfig)


@dataclasses.dataclass
class TaskRunConfig(RunConfigBase):
  """Top-level config of a task run (``mjx-musc experiment=wiping`` / ``drawing``)."""

  experiment: TaskExperimentConfig = dataclasses.field(default_factory=TaskExperimentConfig)


def _window(where: str, pair: Sequence[float], duration: float) -> None:
  if len(pair) != 2 or not 0 <= pair[0] < pair[1] <= duration + 1e-9:
    raise ConfigError(f"{where} must be [start, end] with 0 <= start < end <= "
                      f"experiment.path.duration ({duration}), got {list(pair)}")



def validate_task(cfg: TaskRunConfig) -> TaskRunConfig:
  """Range checks of a task config that need no model; returns ``cfg``.

  Names (sites, the object, muscles) and reachability are checked against the scene
  when it loads (:func:`mjx_musc.protocol.tasks.load_task`).

  Raises:
    ConfigError: naming the field.
  """
  check_common(cfg)
  e = cfg.experiment
  if int(e.n_variations) != e.n_variations or e.n_variations <= 0:
    raise ConfigError(f"experiment.n_variations must be a positive integer, got "
                      f"{e.n_variations}")
  check_positive("experiment.batch_size", e.batch_size)
  for key in ("methods", "masked_methods"):
    if key == "methods" and not e.methods:
      raise ConfigError("experiment.methods: list at least one method")
    try:
      get_methods(getattr(e, key))
    except ConfigError as err:
      raise ConfigError(f"experiment.{key}: {err}") from None
    check_paper_references(getattr(e, key), f"experiment.{key}", "the task protocol",
                           also=("taught", "orig"))
  if e.masked_methods and not e.masked_muscles:
    raise ConfigError("experiment.masked_muscles: list the muscles the masked_methods leave "
                      "out (or empty masked_methods)")
  if e.f_max is not None:
    check_positive("experiment.f_max", e.f_max)
  check_mae_source(e)
  if not 0 <= e.plot_variation < e.n_variations:
    raise ConfigError(f"experiment.plot_variation must be in [0, n_variations), got "
                      f"{e.plot_variation}")
  check_positive("experiment.contact_threshold", e.contact_threshold)
  check_path(e.path, "experiment.path")
  _window("experiment.window", e.window, e.path.duration)
  _window("experiment.guide.hold", e.guide.hold, e.path.duration)
  check_ik(e.ik, "experiment.ik")
  check_guide(e.guide, "experiment.guide")
  check_variation(e.variation, "experiment.variation")
  vid = e.video
  check_video(vid, "experiment.video")
  if not 0 <= vid.variation < e.n_variations:
    raise ConfigError(f"experiment.video.variation must be in [0, n_variations), got "
                      f"{vid.variation}")
  unknown = [m for m in vid.methods
             if m not in e.methods and m not in [f"{x}-mask" for x in e.masked_methods]]
  if unknown:
    raise ConfigError(f"experiment.video.methods: {unknown} are not reproduced in this run "
                      f"(experiment.methods / masked_methods)")
  check_ctrl_solve(e.ctrl, "experiment.ctrl")
  return cfg


def task_stages(cfg: TaskRunConfig) -> list[str]:
  """A task run's stages, in order (the MAE's when it trains one)."""
  return (["load"] + (list(TRAIN_STAGES) if trains_mae(cfg.experiment) else [])
          + ["teach", "table", "plot", "video"])


def _banner(cfg: TaskRunConfig, where: str) -> str:
  exp = cfg.experiment
  n_meth = len(exp.methods) + len(exp.masked_methods)
  return (f"mjx-musc {exp.name} ({exp.kind}): {exp.n_variations} variations × "
          f"{n_meth} reproductions, limiter {'on' if exp.limiter else 'off'} in teaching, "
          f"body model {exp.body_model}, on {where}")


# -------------------------------------------------------------------------- the run


def _metric_order(kind: str) -> list[str]:
  base = ["contact_fraction", "mean_normal_force_n", "path_error_mm", "E_deg"]
  if kind == "drawing":
    return ["trace_distance_mm", "circularity_error", "contact_fraction", "path_error_mm",
            "E_deg", "circle_radius_mm", "mean_normal_force_n"]
  return base


def run_task(cfg: TaskRunConfig | Mapping[str, Any], *,
             overrides: Sequence[str] | None = None, verbose: bool = True) -> pathlib.Path:
  """Run a task experiment (module docstring) and write a complete run directory.

  Outputs: ``config.yaml``, ``task_table.csv``/``.md`` (row × metric, mean and 95 % CI
  over variations, median, ratios to NONE and THETA with paired bootstrap 95 % CIs:
  :func:`task_table`), ``task_paired.csv`` (each row − ALL over the same variations),
  ``task_per_variation.csv``, ``task.npz`` (no pickle), the task's figure
  (``wiping.png`` / ``drawing.png``), ``task_bars.png``, the rendered sequence
  (``video/``, or a message in ``metrics.json`` where no OpenGL backend exists),
  ``metrics.json``, ``COMPLETE`` last.

  Raises:
    ConfigError: bad config (before any directory is made).
    NonFiniteRolloutError: every variation non-finite (the run is marked ``FAILED``).
  """
  started = start_run(cfg, schema=TaskRunConfig, validate=validate_task, stages=task_stages,
                      banner=_banner, overrides=overrides, verbose=verbose)
  if isinstance(started, pathlib.Path):
    return started  # run.resume=true and this run is complete already
  cfg, progress, backend = started.cfg, started.progress, started.backend
  exp = cfg.experiment
  n_meth = len(exp.methods) + len(exp.masked_methods)
  with progress.stage("load", "loading the scene and planning the path by IK") as st:
    setup = load_task(cfg)
    st.note = setup.note

  metrics: dict[str, Any] = {"experiment": exp.name, "kind": exp.kind,
                             "backend": started.platform, "device": started.device,
                             "rollout_backend": backend,
                             "ik_max_miss_mm": 1e3 * float(np.max(setup.ik.error[:, 0]))}
  with started.run_dir() as run:
    # The body model never sees the scene's objects (its data would hit them).
    free = dataclasses.replace(setup, body=without_contacts(setup.body))
    model = body_model_for(run, started, free, metrics)

    n_roll = exp.n_variations * (2 + n_meth)
    with progress.stage("teach", f"original, teaching and reproductions ({n_roll} rollouts "
                        f"of {exp.path.duration:g} s with contacts)") as st:
      var = draw_variations(exp, setup)
      res = teach_and_reproduce_task(exp, setup, model, var, say=progress.say, backend=backend)
      steps = n_roll * setup.spec.physics_steps
      run_s = res.seconds["teaching"] + res.seconds["reproduction"]
      metrics["rollouts"] = {"seconds": res.seconds, "rollouts": n_roll, "physics_steps": steps,
                             "physics_steps_per_s": steps / max(run_s, 1e-9)}
      st.note = ", ".join(f"{k} {v:.1f} s" for k, v in res.seconds.items())
      sanity.record_sanity(
          physics_reports(setup.body, original_tension=res.tension[:, 0],
                          original_theta=res.theta[:, 0], theta_ref=res.original.theta_ref,
                          teaching_tension=res.tension[:, 1],
                          original_path_length=res.path_length[:, 0],
                          teaching_theta=res.theta[:, 1],
                          teaching_path_length=res.path_length[:, 1],
                          f_ref=res.original.f_ref, keys=sanity.TASK_KEYS),
          metrics=metrics, say=progress.say, mjcf=cfg.body.mjcf,
          save=lambda m: run.write_json("metrics.json", m),
          fail=cfg.run.physics_check == "fail")

    with progress.stage("table", "task metrics, tables, arrays") as st:
      bad, excluded = nonfinite_variations(res)
      if excluded:
        progress.say(f"      WARNING: {len(excluded)} variation(s) with NaN/inf left out of "
                     f"every row: {excluded[:10]}")
      if bad.all():
        raise NonFiniteRolloutError(np.nonzero(bad)[0], ["theta"], f"every variation of {exp.name}")
      valid = ~bad
      values = task_metrics(exp, setup, var, res)
      rows = task_table(values, res.names, valid)
      paired = paired_table(values, res.names, valid)
      run.write_csv("task_table.csv", rows)
      order = _metric_order(exp.kind)
      run.write_text("task_table.md", task_table_markdown(rows, order))
      if paired:
        run.write_csv("task_paired.csv", paired)
      run.write_csv("task_per_variation.csv",
                    _per_variation(values, res.names, var, valid, setup.object_pos))
      run.save_npz("task.npz", _arrays(setup, var, res, valid))
      metrics["table"] = rows
      metrics["paired_vs_ALL"] = paired
      metrics["excluded_variations"] = excluded
      metrics["summary"] = _summary(exp, rows, paired, values, res.names, valid)
      st.note = "task_table.csv, task_table.md, task_paired.csv, task_per_variation.csv, task.npz"

    with progress.stage("plot", "figures") as st:
      i = exp.plot_variation
      figure = wiping_figure if exp.kind == "wiping" else drawing_figure
      plotting.save_figure(figure(exp, setup, var, res, i), run.file(f"{exp.kind}.png"))
      plotting.save_figure(bars_figure(rows, order[:4], f"{exp.kind}: mean and 95 % CI over "
                                       f"{int(valid.sum())} variations"),
                           run.file("task_bars.png"))
      st.note = f"{exp.kind}.png, task_bars.png"

    with progress.stage("video", "rendering original, teaching and reproductions") as st:
      metrics["video"] = task_video(run.file("video"), exp.video, setup, var, res)
      st.note = metrics["video"]["message"]

    started.write_metrics(run, metrics)

  if verbose:
    print()
    print(f"{exp.kind}: mean [95 % CI] over {int(valid.sum())} variations (window "
          f"{exp.window[0]:g}–{exp.window[1]:g} s):")
    print(format_task_table(rows, order), end="")
    for line in metrics["summary"]["lines"]:
      print(line)
    print(f"done in {metrics['total_s']:.1f} s: {run.path}")
  return run.path


def _per_variation(values: Mapping[str, np.ndarray], names: Sequence[str], var: Variations,
                   valid: np.ndarray, nominal_pos: np.ndarray) -> list[dict[str, Any]]:
  rows = []
  for i in range(len(valid)):
    offset = 1e3 * (var.object_pos[i] - nominal_pos)  # from where the robot planned, mm
    for j, name in enumerate(names):
      row = {"variation": i, "row": name, "finite": bool(valid[i]),
             **{f"object_d{a}_mm": float(offset[k]) for k, a in enumerate("xyz")},
             "object_yaw_deg": float(np.rad2deg(var.object_yaw[i])),
             "guide_stiffness": float(var.stiffness[i]), "guide_depth_mm": 1e3 * float(var.depth[i])}
      row.update({k: float(x[i, j]) for k, x in values.items()})
      rows.append(row)
  return rows


def _arrays(setup: TaskSetup, var: Variations, res: TaskResult, valid: np.ndarray
            ) -> dict[str, np.ndarray]:
  return {"names": np.asarray(res.names), "valid": valid, "theta_ref": setup.theta_ref,
          "plan": setup.plan, "path_local": setup.path_local, "theta": res.theta,
          "site_pos": res.site_pos, "contact_force": res.contact_force,
          "external_force": res.external_force, "guide": res.guide, "E": res.E,
          "object_pos": var.object_pos, "object_yaw": var.object_yaw,
          "guide_stiffness": var.stiffness, "guide_depth": var.depth,
          "l_ref": np.asarray(res.original.l_ref), "f_ref": np.asarray(res.original.f_ref),
          "joint_names": np.asarray(setup.body.spec.joint_names),
          "muscle_names": np.asarray(setup.body.spec.muscle_names)}


def _summary(exp: TaskExperimentConfig, rows: Sequence[Mapping[str, Any]], paired: Sequence[Mapping[str, Any]],
             values: Mapping[str, np.ndarray], names: Sequence[str], valid: np.ndarray
             ) -> dict[str, Any]:
  """The task's headline numbers (what the paper's figure shows) as lines and values.

  Wiping also splits the variations by the paper's situation — the original leaving the
  face (contact on less than half of the stroke) — and gives each row's mean contact
  fraction, normal force and path error in both groups (``split``), and the paper's
  failure case with intervals (:func:`_wiping_misses`).
  """
  get = lambda row, key: next((r for r in rows if r["row"] == row and r["metric"] == key), None)
  fmt = lambda r, unit="": (f"{r['mean']:.3g}{unit} [{r['ci95_low']:.3g}, {r['ci95_high']:.3g}]"
                            if r is not None else "—")
  lines, out = [], {}
  if exp.kind == "wiping":
    for name in ("original", "teaching", "ALL", "NONE", "THETA"):
      r = get(name, "contact_fraction")
      if r is not None:
        out[f"{name}_contact_fraction"] = r["mean"]
        lines.append(f"vertical-face contact, {name}: {fmt(r)}")
    c = values["contact_fraction"]
    off = valid & (c[:, names.index("original")] < 0.5)
    groups = {"original_off_face": off, "original_on_face": valid & ~off}
    out["split"] = {
        g: {"n": int(m.sum()), **{name: {k: float(np.mean(values[k][m, j])) if m.any()
                                          else float("nan")
                                          for k in ("contact_fraction", "mean_normal_force_n",
                                                    "path_error_mm")}
                                  for j, name in enumerate(names)}}
        for g, m in groups.items()}
    for g, label in (("original_off_face", "original off the face (< 50 % contact)"),
                     ("original_on_face", "original on the face")):
      block = out["split"][g]
      shown = ", ".join(f"{name} {block[name]['contact_fraction']:.2f}"
                        for name in ("original", "teaching", "ALL", "NONE", "THETA")
                        if name in block)
      lines.append(f"{label}, {block['n']} variations: contact {shown}")
    misses, more = _wiping_misses(values, names, valid, off)
    out |= misses
    lines += more
  else:
    for name in ("ALL", "ALL-mask", "NONE", "THETA", "original"):
      r = get(name, "trace_distance_mm")
      if r is not None:
        out[f"{name}_trace_distance_mm"] = r["mean"]
        lines.append(f"trace distance to the taught circle, {name}: {fmt(r, ' mm')} "
                     f"(n={r['n']})")
    for p in paired:
      if p["metric"] == "trace_distance_mm" and p["row"] in ("NONE", "THETA", "ALL-mask"):
        lines.append(f"  {p['row']} − ALL: {p['mean_diff']:.3g} mm [{p['ci95_low']:.3g}, "
                     f"{p['ci95_high']:.3g}] (paired, n={p['n']})")
  return {"lines": lines, **out}


#: The rows of the wiping failure case's table and its paired differences ``a − b``.
MISS_ROWS = ("original", "teaching", "ALL", "NONE", "THETA")


MISS_PAIRS = (("ALL", "NONE"), ("ALL", "THETA"), ("THETA", "NONE"))


MISS_METRICS = ("contact_fraction", "mean_normal_force_n", "path_error_mm", "E_deg")


def _wiping_misses(values: Mapping[str, np.ndarray], names: Sequence[str], valid: np.ndarray,
                   miss: np.ndarray) -> tuple[dict[str, Any], list[str]]:
  """The paper's failure case: the variations where the original misses the face.

  Args:
    values: ``{metric: (V, R)}`` (:func:`task_metrics`).
    names: the ``R`` row names.
    valid: ``(V,)`` finite variations.
    miss: ``(V,)`` valid variations whose original touched less than half the stroke.

  Returns:
    ``({n_variations, n_valid, original_misses_share, original_misses, original_touches},
    lines)``: ``original_misses`` holds each row's (all rows) mean and Student-t 95 % CI
    (:func:`task_table` over those variations) of :data:`MISS_METRICS` under ``rows`` and
    the paired differences :data:`MISS_PAIRS` (:func:`paired_table`) under ``paired``;
    ``original_touches`` the original's path error where it keeps contact (the rest);
    ``original_misses.teaching_touches`` counts the misses where the teaching has contact
    (>= 0.5: the teacher reached the face).
  """
  keys = [k for k in MISS_METRICS if k in values]
  sub = {k: values[k] for k in keys}
  n_valid = int(valid.sum())
  touch = valid & ~miss
  cell = lambda r: {k: r[k] for k in ("n", "mean", "ci95_low", "ci95_high")}
  table = {(r["row"], r["metric"]): r for r in task_table(sub, names, miss)}
  rows = {name: {k: cell(table[(name, k)]) for k in keys if (name, k) in table}
          for name in names}
  diffs = {(p["row"], p["reference"], p["metric"]): p
           for ref in dict.fromkeys(b for _, b in MISS_PAIRS)
           for p in paired_table(sub, names, miss, reference=ref)}
  paired = [diffs[(a, b, k)] for a, b in MISS_PAIRS for k in keys if (a, b, k) in diffs]
  # The failure case is taught only where the teacher got the hand onto the face.
  teaching_touches = int((miss & (values["contact_fraction"][:, list(names).index("teaching")]
                                  >= 0.5)).sum())
  j = list(names).index("original")
  on = next(r for r in task_table({"path_error_mm": values["path_error_mm"][:, j:j + 1]},
                                  ["original"], touch))
  out = {"n_variations": int(len(valid)), "n_valid": n_valid,
         "original_misses_share": float(miss.sum() / max(n_valid, 1)),
         "original_misses": {"n": int(miss.sum()), "teaching_touches": teaching_touches,
                             "rows": rows, "paired": paired},
         "original_touches": {"n": int(touch.sum()), "path_error_mm": cell(on)}}
  ci = lambda r, of: (f"{r['mean']:.3g} [{r['ci95_low']:.3g}, {r['ci95_high']:.3g}]"
                      + (f" (n={r['n']})" if r["n"] < of else ""))
  lines = [f"original misses the face (contact < 0.5) in {int(miss.sum())} of {n_valid} "
           f"variations (share {out['original_misses_share']:.2f}; the teaching touches in "
           f"{teaching_touches} of them); where the original touches ({int(touch.sum())}): "
           f"path error {ci(on, touch.sum()) if touch.any() else '—'} mm"]
  if miss.any():
    for k in keys:
      lines.append(f"  where the original misses, {k}: " + ", ".join(
          f"{name} {ci(rows[name][k], miss.sum())}" for name in MISS_ROWS
          if k in rows.get(name, {}) and np.isfinite(rows[name][k]["mean"])))
    for a, b in MISS_PAIRS:
      got = [p for p in paired if p["row"] == a and p["reference"] == b]
      if got:
        lines.append(f"  {a} − {b} (paired, n={got[0]['n']}): " + ", ".join(
            f"{p['metric']} {p['mean_diff']:+.3g} [{p['ci95_low']:.3g}, {p['ci95_high']:.3g}]"
            for p in got))
  return out, lines
