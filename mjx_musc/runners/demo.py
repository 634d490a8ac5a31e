"""The simulation demo: random reachable postures held under random smooth pushes.

:func:`run_demo` is what ``mjx-musc experiment=demo`` (and ``experiments/demo.py``) runs;
it is a plain library function, callable from a notebook with a :class:`DemoConfig`::

  from mjx_musc.runners.registry import load_config
  from mjx_musc.runners.demo import run_demo
  run_dir = run_demo(load_config(["experiment=demo", "experiment.n_scenarios=4"]))

Stages (each printed with its wall time; :func:`demo_stages`): load the body and build the
parameters, build ``B`` random-push scenarios
(:func:`mjx_musc.model.scenarios.random_push_scenarios`), compile and run one batched
rollout, save (recording, scenarios, metrics, summary) and plot. A NaN/inf in the
recording fails the run with the scenario indices named; the run directory then holds
``FAILED`` (and the recording, for inspection), never ``COMPLETE``.

Metrics are sampled at the keyframes (every ``controller.keyframe_period``), so maxima
are maxima over keyframe samples, not over every physics step.

The demo's config (:class:`DemoConfig`, ``configs/experiment/demo.yaml``) and its range
checks (:func:`validate_demo`) are here, beside the runner.
"""

from __future__ import annotations

import dataclasses
import math
import os
import pathlib
import time
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import jax
import mujoco
import numpy as np

from mjx_musc.errors import ConfigError
from mjx_musc.model import scenarios
from mjx_musc.report import plotting, sanity
from mjx_musc.runners.lifecycle import RunConfigBase, check_common, start_run
from mjx_musc.runs import load_npz
from mjx_musc.schema import check_nonneg, check_positive
from mjx_musc.sim import reference, rollouts, simulate
from mjx_musc.sim.body import Body, load_body
from mjx_musc.sim.params import SimParams, broadcast_params, sim_params
from mjx_musc.sim.simulate import Recording, RolloutSpec, Scenario

# --------------------------------------------------------------------------- config


@dataclasses.dataclass
class DemoExperimentConfig:
  """The simulation demo: random reachable postures held under random smooth pushes.

  Attributes:
    kind: which experiment runs (``demo``); picks the schema and the run function.
    name: experiment name; default run directories are ``<run.root>/<name>/<timestamp>``.
    n_scenarios: scenarios ``B`` simulated in one batch.
    n_keyframes: keyframes ``T`` per scenario (duration ``T × controller.keyframe_period``).
    max_force: largest mean force of a push, N.
    n_pushes: pushes per scenario.
    push_duration: ``[shortest, longest]`` push duration, s.
    push_bandwidth: highest frequency of the pushes' wobble, Hz.
    force_scale: multiplies every push (a traced parameter).
    f_min: lowest tension of the posture-holding commands, N.
    seed: PRNG seed of postures, pushes and load-cell noise.
    n_plot: scenarios drawn in the figures (the first ``n_plot``).
  """

  kind: Literal["demo"] = "demo"
  name: str = "demo"
  n_scenarios: int = 8
  n_keyframes: int = 50
  max_force: float = 50.0
  n_pushes: int = 2
  push_duration: list[float] = dataclasses.field(default_factory=lambda: [0.5, 2.0])
  push_bandwidth: float = 1.0
  force_scale: float = 1.0
  f_min: float = 20.0
  seed: int = 0
  n_plot: int = 4


@dataclasses.dataclass
class DemoConfig(RunConfigBase):
  """Top-level config of the demo run (``mjx-musc``)."""

  experiment: DemoExperimentConfig = dataclasses.field(default_factory=DemoExperimentConfig)


def validate_demo(cfg: DemoConfig) -> DemoConfig:
  """Range checks of the demo config that need no model; returns ``cfg``.

  Raises:
    ConfigError: naming the field.
  """
  check_common(cfg)
  e = cfg.experiment
  for key in ("n_scenarios", "n_keyframes", "n_pushes"):
    check_positive(f"experiment.{key}", getattr(e, key))
  for key in ("max_force", "push_bandwidth", "force_scale", "f_min", "n_plot"):
    check_nonneg(f"experiment.{key}", getattr(e, key))
  if len(e.push_duration) != 2:
    raise ConfigError(f"experiment.push_duration must be [shortest, longest], got "
                      f"{e.push_duration}")
  lo, hi = e.push_duration
  if not 0 < lo <= hi:
    raise ConfigError(f"experiment.push_duration must satisfy 0 < shortest <= longest, "
                      f"got {e.push_duration}")
  return cfg



def demo_stages(cfg: DemoConfig) -> list[str]:
  """The demo's stages, in order."""
  return ["load", "scenarios", "rollout", "save", "plot"]


def _banner(cfg: DemoConfig, where: str) -> str:
  exp = cfg.experiment
  return (f"mjx-musc {exp.name}: {exp.n_scenarios} scenarios × "
          f"{exp.n_keyframes * cfg.controller.keyframe_period:g} s on {where}")


# -------------------------------------------------------------------------- the run


def build_scenarios(body: Body, params: SimParams, spec: RolloutSpec,
                    exp: DemoExperimentConfig, *, backend: str = "mjx") -> Scenario:
  """``exp.n_scenarios`` random reachable postures held under random pushes; the posture
  commands come from the rollouts' engine (``backend``), so a C run compiles no CTRL
  program."""
  return scenarios.random_push_scenarios(
      jax.random.PRNGKey(exp.seed), body, params, exp.n_scenarios, spec.n_keyframes,
      max_force=exp.max_force, n_pushes=exp.n_pushes, duration=tuple(exp.push_duration),
      bandwidth=exp.push_bandwidth, f_min=exp.f_min, keyframe_period=spec.keyframe_period,
      backend=backend)


def simulate_batch(body: Body, params: SimParams, scen: Scenario, spec: RolloutSpec, *,
                   backend: str = "mjx") -> tuple[Recording, dict[str, float]]:
  """Compile (ahead of time, timed apart) and run the batched rollout.

  With ``backend="c"`` (:mod:`mjx_musc.sim.rollouts`) nothing compiles: ``compile_s`` is 0.

  Returns:
    The recording (on the host, NumPy leaves) and ``{"compile_s", "run_s"}``.
  """
  batch = int(np.shape(scen.qpos0)[0])
  if backend != "mjx":
    t0 = time.perf_counter()
    rec = rollouts.recording(rollouts.batch_rollout_chunks(
        body, broadcast_params(params, batch), scen, spec, chunk=batch,
        keep=rollouts.ALL_SIGNALS, backend=backend))
    return rec, {"compile_s": 0.0, "run_s": time.perf_counter() - t0}
  data0 = simulate.initial_data(body)
  pb = broadcast_params(params, batch)
  t0 = time.perf_counter()
  run = simulate.compile_batch_rollout(body.mjx_model, data0, pb, scen, spec)
  t1 = time.perf_counter()
  rec = jax.block_until_ready(run(pb, scen))
  t2 = time.perf_counter()
  return jax.device_get(rec), {"compile_s": t1 - t0, "run_s": t2 - t1}


def flat_arrays(tree: Any) -> dict[str, np.ndarray]:
  """NumPy arrays of a pytree's leaves, named by their dotted paths (``push.start``)."""
  out = {}
  for path, leaf in jax.tree_util.tree_leaves_with_path(tree):
    out[jax.tree_util.keystr(path).lstrip(".")] = np.asarray(leaf)
  return out


def site_rest_positions(body: Body, qpos0: np.ndarray, site_ids: Sequence[int]) -> np.ndarray:
  """``(B, n_sites, 3)`` site positions at the postures ``qpos0`` ``(B, nq)`` (C MuJoCo)."""
  m = body.mj_model
  d = mujoco.MjData(m)
  out = np.zeros((qpos0.shape[0], len(site_ids), 3))
  for b in range(qpos0.shape[0]):
    d.qpos[:] = qpos0[b]
    mujoco.mj_kinematics(m, d)
    out[b] = d.site_xpos[list(site_ids)]
  return out


def _hand_index(body: Body) -> int | None:
  ids = list(body.spec.record_site_ids)
  if not ids:
    return None
  return ids.index(body.spec.force_site_id) if body.spec.force_site_id in ids else 0


def scenario_metrics(body: Body, rec: Recording, theta_ref: np.ndarray,
                     hand_rest: np.ndarray | None) -> list[dict[str, Any]]:
  """One row of metrics per scenario (keyframe samples; SI converted to N, mm, deg)."""
  names = body.spec.muscle_names
  tension = np.asarray(rec.tension)
  theta, qvel = np.asarray(rec.theta), np.asarray(rec.qvel)
  push = np.linalg.norm(np.asarray(rec.external_force), axis=-1)
  theta_err = np.rad2deg(np.abs(theta - theta_ref[:, None, :]))
  h = _hand_index(body)
  rows = []
  for b in range(tension.shape[0]):
    j = int(np.argmax(tension[b].max(axis=0)))
    row: dict[str, Any] = {
        "scenario": b,
        "max_push_n": float(push[b].max()),
        "max_tension_n": float(tension[b].max()),
        "max_tension_muscle": names[j],
        "min_tension_n": float(tension[b].min()),
        "max_delta_l_e_mm": float(1e3 * np.abs(np.asarray(rec.delta_l_e)[b]).max()),
        "max_theta_err_deg": float(theta_err[b].max()),
        "final_theta_err_deg": float(theta_err[b, -1].max()),
        "final_joint_speed_dps": float(np.rad2deg(np.abs(qvel[b, -1])).max()),
    }
    if h is not None and hand_rest is not None:
      disp = 1e3 * np.linalg.norm(np.asarray(rec.site_pos)[b, :, h] - hand_rest[b], axis=-1)
      row["hand_disp_max_mm"] = float(disp.max())
      row["hand_disp_final_mm"] = float(disp[-1])
    if np.asarray(rec.contact_force).shape[-1]:
      row["max_contact_n"] = float(np.asarray(rec.contact_force)[b].max())
    rows.append(row)
  return rows


def _aggregate(rows: Sequence[Mapping[str, Any]]) -> dict[str, dict[str, float]]:
  out = {}
  for key, value in rows[0].items():
    if key == "scenario" or not isinstance(value, float):
      continue
    v = np.asarray([r[key] for r in rows], dtype=float)
    out[key] = {"mean": float(v.mean()), "min": float(v.min()), "max": float(v.max())}
  return out


def format_table(rows: Sequence[Mapping[str, Any]], max_rows: int = 20) -> str:
  """A short fixed-width table of the per-scenario metrics."""
  cols = [("scenario", "scen", "{:d}"), ("max_push_n", "push N", "{:.1f}"),
          ("max_tension_n", "max f N", "{:.0f}"), ("max_tension_muscle", "(muscle)", "{}"),
          ("min_tension_n", "min f N", "{:.0f}"), ("max_delta_l_e_mm", "Δl_e mm", "{:.2f}"),
          ("max_theta_err_deg", "θerr° max", "{:.1f}"),
          ("final_theta_err_deg", "θerr° end", "{:.1f}"),
          ("hand_disp_max_mm", "hand mm max", "{:.1f}"),
          ("hand_disp_final_mm", "hand mm end", "{:.1f}"),
          ("final_joint_speed_dps", "speed°/s end", "{:.2f}"),
          ("max_contact_n", "contact N", "{:.1f}")]
  cols = [c for c in cols if c[0] in rows[0]]
  cells = [[fmt.format(r[k]) for k, _, fmt in cols] for r in rows[:max_rows]]
  widths = [max(len(h), *(len(c[i]) for c in cells)) for i, (_, h, _) in enumerate(cols)]
  line = lambda items: "  ".join(s.rjust(w) if i != 3 else s.ljust(w)
                                 for i, (s, w) in enumerate(zip(items, widths)))
  out = [line([h for _, h, _ in cols])] + [line(c) for c in cells]
  if len(rows) > max_rows:
    out.append(f"... {len(rows) - max_rows} more rows in summary.csv")
  return "\n".join(out)


def run_demo(cfg: DemoConfig | Mapping[str, Any], *, overrides: Sequence[str] | None = None,
             verbose: bool = True) -> pathlib.Path:
  """Run the simulation demo and write a complete run directory.

  Args:
    cfg: a :class:`DemoConfig`, or a dict / composed Hydra config converted into one
      (:func:`mjx_musc.runners.lifecycle.start_run`).
    overrides: the command-line overrides, recorded in ``overrides.yaml``.
    verbose: print progress, timings and the summary table.

  Returns:
    The run directory (holding ``COMPLETE``; with ``run.resume=true``, the same run
    found complete there, skipped: :func:`mjx_musc.runs.completed_run`).

  Raises:
    ConfigError: bad config (before any directory is made) or unusable ``run.dir``.
    NonFiniteRolloutError: NaN/inf in the rollout, naming the scenarios; the run
      directory is marked ``FAILED``.
  """
  started = start_run(cfg, schema=DemoConfig, validate=validate_demo, stages=demo_stages,
                      banner=_banner, overrides=overrides, verbose=verbose)
  if isinstance(started, pathlib.Path):
    return started  # run.resume=true and this run is complete already
  cfg, progress, backend = started.cfg, started.progress, started.backend
  exp = cfg.experiment

  with progress.stage("load", "loading body and parameters") as st:
    body = load_body(cfg.body)
    params = sim_params(body, cfg.controller, cfg.realism, force_scale=exp.force_scale)
    spec = simulate.rollout_spec(body, exp.n_keyframes, cfg.controller)
    st.note = (f"{cfg.body.mjcf}: {body.n_muscles} muscles, {len(body.spec.joint_names)} "
               f"joints, {spec.physics_steps} physics steps of {spec.dt * 1e3:g} ms each")

  with started.run_dir() as run:
    with progress.stage("scenarios", f"building {exp.n_scenarios} random-push scenarios"):
      scen = build_scenarios(body, params, spec, exp, backend=backend)
      scen = jax.block_until_ready(scen)

    with progress.stage("rollout", "compiling and running the batched rollout"
                        if backend == "mjx" else "running the batched rollout (C MuJoCo)") as st:
      rec, timing = simulate_batch(body, params, scen, spec, backend=backend)
      steps = exp.n_scenarios * spec.physics_steps
      rate = steps / timing["run_s"] if timing["run_s"] > 0 else math.inf
      st.note = (f"compile {timing['compile_s']:.1f} s, run {timing['run_s']:.2f} s: "
                 f"{steps:,} physics steps, {rate:,.0f} steps/s")

    with progress.stage("save", "saving recording and metrics") as st:
      run.save_npz("recording.npz", flat_arrays(rec))
      scen_np = flat_arrays(scen)
      theta_ref = scen_np["qpos0"][:, np.asarray(body.spec.qpos_adr)]
      run.save_npz("scenarios.npz", {**scen_np, "theta_ref": theta_ref})
      simulate.check_finite(rec, context=f"the {exp.name} rollout")
      h = _hand_index(body)
      rest = (site_rest_positions(body, scen_np["qpos0"], body.spec.record_site_ids)
              if h is not None else None)
      hand_rest = rest[:, h] if rest is not None else None
      rows = scenario_metrics(body, rec, theta_ref, hand_rest)
      metrics = {
          "experiment": exp.name,
          "rollout_backend": backend,
          "n_scenarios": exp.n_scenarios,
          "n_keyframes": exp.n_keyframes,
          "duration_s": spec.duration,
          "keyframe_period_s": spec.keyframe_period,
          "control_period_s": spec.control_period,
          "physics_dt_s": spec.dt,
          "physics_steps_per_scenario": spec.physics_steps,
          "physics_steps_total": steps,
          "compile_s": timing["compile_s"],
          "run_s": timing["run_s"],
          "physics_steps_per_s": rate,
          "stage_s": dict(progress.seconds),
          "muscle_names": list(body.spec.muscle_names),
          "joint_names": list(body.spec.joint_names),
          "aggregate": _aggregate(rows),
          "scenarios": rows,
      }
      sanity.record_sanity(
          [sanity.physics_sanity(
              rec.tension, body.unit["motor_tension_limit"], what="held postures",
              theta=rec.theta, theta_target=theta_ref[:, None, :],
              # A push's deflection is what the demo shows, not a posture error.
              posture_samples=np.linalg.norm(np.asarray(rec.external_force), axis=-1) < 0.5,
              muscle_names=body.spec.muscle_names, joint_names=body.spec.joint_names,
              path_length=rec.tendon_length,
              path_length_c=reference.path_lengths(body, rec.theta),
              # What the holding commands asked for (B, n): recomputed only if a motor-limit
              # message needs it (build_scenarios keeps the commands alone).
              needed_tension=lambda: np.asarray(scenarios.batch_posture_commands(
                  body, params, theta_ref, exp.f_min, backend=backend)[2]),
              keys=sanity.DEMO_KEYS)],
          metrics=metrics, say=progress.say, mjcf=cfg.body.mjcf,
          save=lambda m: run.write_json("metrics.json", m),
          fail=cfg.run.physics_check == "fail")
      run.write_json("metrics.json", metrics)
      run.write_csv("summary.csv", rows)
      st.note = "recording.npz, scenarios.npz, metrics.json, summary.csv"

    n_plot = min(exp.n_plot, exp.n_scenarios)
    with progress.stage("plot", f"plotting {n_plot} scenario(s)") as st:
      if n_plot:
        time_axis = spec.keyframe_period * (np.arange(spec.n_keyframes) + 1)
        figs = plotting.demo_figures(
            time_axis, rec, joint_names=body.spec.joint_names,
            muscle_names=body.spec.muscle_names, theta_ref=theta_ref,
            hand_rest=hand_rest, hand_index=h or 0,
            hand_name=cfg.body.record_sites[h or 0] if h is not None else "",
            f_max=cfg.controller.limiter.f_max,
            limiter_enabled=cfg.controller.limiter.enabled, which=range(n_plot))
        if h is None:
          figs.pop("hand_path")
        for name, fig in figs.items():
          plotting.save_figure(fig, run.file(f"{name}.png"))
        st.note = ", ".join(f"{n}.png" for n in figs)

  if verbose:
    print()
    print(format_table(rows))
    print()
    print(f"done in {started.elapsed():.1f} s: {run.path}")
  return run.path


def load_recording(path: str | os.PathLike) -> Recording:
  """A :class:`~mjx_musc.sim.simulate.Recording` of NumPy arrays from a demo run's
  ``recording.npz`` (written by :func:`run_demo`).

  ``path`` may be the file or its run directory.
  """
  path = pathlib.Path(path)
  if path.is_dir():
    path = path / "recording.npz"
  arrays = load_npz(path)
  names = list(Recording.__dataclass_fields__)
  missing = [n for n in names if n not in arrays]
  if missing:
    raise ValueError(f"{path}: not a recording (missing {missing})")
  return Recording(**{n: arrays[n] for n in names})
