"""Box wiping and drawing (mjx_musc.protocol.tasks): the real run function end to end on tiny
configs (2 variations, a 4 s path, 3 methods, the exact body model), the task metrics,
and bad scene configs.
"""

from __future__ import annotations

import csv
import json
import sys
import types

import numpy as np
import pytest

from mjx_musc import cli, runs
from mjx_musc.protocol import tasks
from mjx_musc.report import tasks as task_report
from mjx_musc.runners import tasks as task_runner
from mjx_musc.runners.registry import load_config
from mjx_musc.runners.tasks import validate_task
from mjx_musc.errors import ConfigError

COMMON = ["run.jax_cache_dir=null", "experiment.body_model=exact", "experiment.n_variations=2",
          "experiment.methods=[ALL,NONE,THETA]", "experiment.path.duration=4.0",
          "experiment.video.width=64", "experiment.video.height=48", "experiment.video.fps=5"]
WIPING = ["experiment=wiping", *COMMON,
          "experiment.path.waypoints=[[-0.1,-0.02,0.181],[-0.16,-0.02,0.22],"
          "[-0.151,-0.02,0.12],[-0.151,-0.02,0.02]]",
          "experiment.path.times=[0.0,1.0,2.0,4.0]", "experiment.window=[2.2,4.0]",
          "experiment.guide.hold=[1.6,4.0]"]
DRAWING = ["experiment=drawing", *COMMON,
           "experiment.path.waypoints=[[-0.05,-0.04,-0.04],[-0.007,-0.04,-0.04],"
           "[-0.007,0.04,-0.04],[-0.007,0.04,0.04]]",
           "experiment.path.times=[0.0,1.0,2.5,4.0]", "experiment.window=[1.2,4.0]",
           "experiment.guide.hold=[1.0,4.0]"]


def _run(overrides, tmp_path, name):
  return task_runner.run_task(load_config(overrides + [f"run.dir={tmp_path / name}"]), verbose=False)


def _table(path):
  with open(path / "task_table.csv") as f:
    return {(r["row"], r["metric"]): r for r in csv.DictReader(f)}


def _check_run(path, kind, rows):
  for f in ("config.yaml", "metrics.json", "task_table.csv", "task_table.md", "task_paired.csv",
            "task_per_variation.csv", "task.npz", f"{kind}.png", "task_bars.png", runs.COMPLETE):
    assert (path / f).is_file(), f
  table = _table(path)
  for row in rows:
    for metric in ("contact_fraction", "mean_normal_force_n", "path_error_mm"):
      r = table[(row, metric)]
      assert int(r["n"]) == 2 and np.isfinite(float(r["mean"])), (row, metric, r)
  for row in rows[2:]:
    assert np.isfinite(float(table[(row, "E_deg")]["mean"]))
    # Median and the paired bootstrap ratios to NONE and THETA (each against itself [1, 1]).
    r = table[(row, "E_deg")]
    assert np.isfinite(float(r["median"]))
    for ref in ("NONE", "THETA"):
      lo, ratio, hi = (float(r[k]) for k in (f"ratio_{ref.lower()}_lo", f"ratio_to_{ref}",
                                             f"ratio_{ref.lower()}_hi"))
      assert lo <= ratio <= hi and (row != ref or lo == hi == 1.0)
  md = (path / "task_table.md").read_text()
  assert "median over variations" in md and "ratio to NONE's mean" in md
  metrics = json.loads((path / "metrics.json").read_text())
  video = metrics["video"]
  if video["rendered"]:  # an OpenGL backend exists (egl/osmesa, chosen or set)
    assert video["frames"] > 0 and video["gl_backend"] in video["message"]
    if video["mp4"]:  # MP4 by default; PNG frames only on request
      assert (path / "video" / "video.mp4").is_file()
      assert not list((path / "video").glob("frame_*.png"))
    else:
      assert video["frames"] == len(list((path / "video").glob("frame_*.png")))
  else:
    assert "MUJOCO_GL" in video["message"], video
  with np.load(path / "task.npz", allow_pickle=False) as z:
    assert list(z["names"]) == rows
    assert z["contact_force"].shape[:2] == (2, len(rows))
  return table, metrics


def test_wiping_end_to_end(tmp_path):
  path = _run(WIPING, tmp_path, "wiping")
  table, metrics = _check_run(path, "wiping", ["original", "teaching", "ALL", "NONE", "THETA"])
  # The teacher presses the hand onto the vertical face for the whole stroke.
  assert float(table[("teaching", "contact_fraction")]["mean"]) > 0.8
  assert float(table[("teaching", "mean_normal_force_n")]["mean"]) > 5.0
  assert abs(float(table[("teaching", "path_error_mm")]["mean"])) <= 1e-9  # the reference (up to rounding)
  assert any("vertical-face contact, ALL" in line for line in metrics["summary"]["lines"])
  split = metrics["summary"]["split"]  # the variations by the original's contact
  assert split["original_off_face"]["n"] + split["original_on_face"]["n"] == 2
  with open(path / "task_per_variation.csv") as f:
    per = [r for r in csv.DictReader(f) if r["row"] == "original"]
  assert sum(float(r["contact_fraction"]) < 0.5 for r in per) == split["original_off_face"]["n"]
  assert all(abs(float(r["object_dx_mm"])) <= 15.0 for r in per)  # within ±position[0]


@pytest.mark.slow  # the whiteboard scene's own programs (CTRL, IK: ~60 s on 2 cores); the wiping run stays in the default run, the muscle mask is checked in test_teaching
def test_drawing_end_to_end_with_the_elbow_mask(tmp_path):
  path = _run(DRAWING, tmp_path, "drawing")
  rows = ["original", "teaching", "ALL", "NONE", "THETA", "ALL-mask"]
  table, metrics = _check_run(path, "drawing", rows)
  for metric in ("trace_distance_mm", "circularity_error", "circle_radius_mm"):
    assert ("ALL-mask", metric) in table
  # The taught trace is its own reference (zero up to the rounding of the distance sums).
  assert abs(float(table[("teaching", "trace_distance_mm")]["mean"])) <= 1e-9
  with np.load(path / "task.npz", allow_pickle=False) as z:
    # The masked ALL differs from ALL only where the two elbow muscles are left out.
    assert not np.allclose(z["theta"][:, rows.index("ALL")], z["theta"][:, rows.index("ALL-mask")])


def test_task_metrics_on_known_shapes():
  t = np.linspace(0, 2 * np.pi, 50, endpoint=False)
  circle = np.c_[0.03 + 0.05 * np.cos(t), -0.01 + 0.05 * np.sin(t)]
  center, radius, err = tasks.fit_circle(circle)
  np.testing.assert_allclose(center, [0.03, -0.01], atol=1e-9)
  assert abs(radius - 0.05) < 1e-9 and err < 1e-9
  s = np.linspace(-1, 1, 200)
  square = np.concatenate([np.c_[s, -np.ones_like(s)], np.c_[np.ones_like(s), s],
                           np.c_[-s, np.ones_like(s)], np.c_[-np.ones_like(s), -s]])
  assert abs(tasks.fit_circle(square)[2] - 0.11) < 0.005  # the value docs/tasks.md gives
  line = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
  np.testing.assert_allclose(tasks.polyline_distance(np.array([[0.5, 0.2], [1.5, 0.5],
                                                               [2.0, 2.0]]), line),
                             [0.2, 0.5, np.sqrt(2.0)])
  win = tasks.window_keyframes(10, 0.2, [0.4, 1.0])
  assert win.tolist() == [False, True, True, True, True, False, False, False, False, False]
  # The guide's circle: one turn in the hold window, held at its ends.
  g = load_config(["experiment=drawing"]).experiment.guide
  times = np.array([0.0, 1.5, 6.5, 11.5, 13.0])
  p = tasks.guide_path(g, np.zeros((5, 3)), times, 0.01)
  np.testing.assert_allclose(p[:, 0], g.center[0] + 0.01)
  np.testing.assert_allclose(np.linalg.norm(p[:, 1:] - np.asarray(g.center)[1:], axis=1),
                             g.radius, atol=1e-12)
  np.testing.assert_allclose(p[1], p[3], atol=1e-12)  # a whole turn
  np.testing.assert_allclose(p[0], p[1])


def test_task_table_median_and_paired_ratio_cis():
  names = ["original", "teaching", "ALL", "NONE", "THETA"]
  none = np.array([1.0, 2.0, 4.0, np.nan])  # undefined in variation 3
  path = np.stack([none, 0 * none, 0.5 * none, none, 2 * none], -1)  # (V=4, R=5)
  radius = np.full((4, 5), 40.0)
  E = np.c_[np.full((4, 2), np.nan), np.ones((4, 3))]
  valid = np.array([True, True, True, True])
  rows = task_report.task_table({"path_error_mm": path, "circle_radius_mm": radius, "E_deg": E},
                          names, valid)
  by = {(r["row"], r["metric"]): r for r in rows}
  r = by[("ALL", "path_error_mm")]
  assert r["n"] == 3 and r["median"] == 1.0  # over the defined values
  assert r["ratio_to_NONE"] == pytest.approx(0.5) and r["ratio_to_THETA"] == pytest.approx(0.25)
  assert r["ratio_none_lo"] == pytest.approx(0.5) and r["ratio_none_hi"] == pytest.approx(0.5)
  assert by[("NONE", "path_error_mm")]["ratio_none_lo"] == 1.0
  assert by[("teaching", "path_error_mm")]["ratio_none_hi"] == 0.0
  assert np.isnan(by[("ALL", "circle_radius_mm")]["ratio_to_NONE"])  # no ratio for a radius
  assert ("original", "E_deg") not in by
  md = task_report.task_table_markdown(rows, ["path_error_mm", "circle_radius_mm"])
  assert "0.50 [0.50, 0.50]" in md and "circle_radius_mm" not in md.split("ratio to")[1]


def test_position_center_shifts_the_same_draws():
  """``variation.position_center`` moves every variation's box by the same offset (the
  uniform draws are kept), so the mean offset is the centre; wiping_miss is that scene."""
  setup = types.SimpleNamespace(object_pos=np.array([0.42, 0.02, 0.85]), object_yaw=0.0)
  base = load_config(["experiment=wiping", "experiment.n_variations=64"]).experiment
  miss = load_config(["experiment=wiping_miss"]).experiment
  assert miss.n_variations == 64 and miss.variation.position == base.variation.position
  center = np.asarray(miss.variation.position_center)
  assert center[0] > 0 and not center[1:].any()  # the box farther than planned
  a, b = tasks.draw_variations(base, setup), tasks.draw_variations(miss, setup)
  np.testing.assert_allclose(b.object_pos - a.object_pos, np.broadcast_to(center, (64, 3)),
                             atol=1e-12)
  np.testing.assert_array_equal(b.object_yaw, a.object_yaw)
  np.testing.assert_array_equal(b.depth, a.depth)
  half = np.asarray(base.variation.position)
  offset = a.object_pos - setup.object_pos
  assert (np.abs(offset) <= half + 1e-12).all()
  assert (np.abs(offset.mean(0)) < half / 4).all()  # centred on the plan by default
  assert (np.abs((b.object_pos - setup.object_pos).mean(0) - center) < half / 4).all()
  with pytest.raises(ConfigError, match=r"^experiment\.variation\.position_center must be 3 "
                     r"finite numbers"):
    validate_task(load_config(["experiment=wiping",
                               "experiment.variation.position_center=[0.02,0.0]"]))


def test_wiping_misses_summary_on_known_values():
  names = ["original", "teaching", "ALL", "NONE", "THETA"]
  c = np.array([[0.2, 1.0, 0.3, 0.2, 0.8], [0.0, 1.0, 0.5, 0.0, 0.6],
                [0.9, 1.0, 0.7, 0.9, 1.0], [0.4, 1.0, 0.1, 0.4, 0.9]])  # (V=4, R=5)
  values = {"contact_fraction": c, "mean_normal_force_n": 10 * c, "path_error_mm": 1 + c}
  valid = np.array([True, True, True, False])  # variation 3: non-finite, left out
  miss = valid & (c[:, 0] < 0.5)
  out, lines = task_runner._wiping_misses(values, names, valid, miss)
  assert out["n_variations"] == 4 and out["n_valid"] == 3
  assert out["original_misses_share"] == pytest.approx(2 / 3)
  assert out["original_misses"]["teaching_touches"] == 2
  rows = out["original_misses"]["rows"]
  assert rows["ALL"]["contact_fraction"]["mean"] == pytest.approx(0.4)
  assert rows["ALL"]["contact_fraction"]["n"] == 2
  paired = {(p["row"], p["reference"], p["metric"]): p for p in out["original_misses"]["paired"]}
  assert list(dict.fromkeys((p["row"], p["reference"]) for p in paired.values())) == [
      ("ALL", "NONE"), ("ALL", "THETA"), ("THETA", "NONE")]
  d = paired[("ALL", "THETA", "contact_fraction")]
  assert d["mean_diff"] == pytest.approx(-0.3) and d["ci95_low"] < -0.3 < d["ci95_high"]
  touch = out["original_touches"]
  assert touch["n"] == 1 and touch["path_error_mm"]["mean"] == pytest.approx(1.9)
  assert lines[0].startswith("original misses the face (contact < 0.5) in 2 of 3")


@pytest.mark.parametrize("override, message", [
    ("experiment.object=shelf", r"experiment.object: the scene 'arm_box' has no body 'shelf'"),
    ("experiment.object=torso", r"experiment.object: body 'torso' of 'arm_box' is not a mocap"),
    ("body.contact_geoms=[]", r"body.contact_geoms: list a geom of the task's object 'box'"),
    ("experiment.ik.sites=[pen_tip]", r"body.record_sites: list the task's tool site"),
    ("body.force_site=pen_tip", r"body.force_site \('pen_tip'\) must be the task's tool site"),
    ("experiment.path.duration=12.1", r"experiment.path.duration \(12.1\) must be a multiple"),
    ("experiment.masked_methods=[ALL]", r"experiment.masked_muscles: list the muscles"),
])
def test_bad_scene_config_is_named(override, message):
  with pytest.raises(ConfigError, match=message):
    tasks.load_task(load_config(["experiment=wiping", override]))


def test_unreachable_path_is_an_error_not_a_clip():
  far = "experiment.path.waypoints=[[0.0,0.0,0.2],[0.0,0.0,0.2],[0.9,0.0,0.2],[0.9,0.0,0.2]]"
  # The wiping run's path shape (20 targets): its IK program, no compile of its own.
  with pytest.raises(ConfigError, match=r"experiment.path.waypoints: \d+ of 20 targets are "
                     r"out of reach; worst: site 'hand'"):
    tasks.load_task(load_config(["experiment=wiping", far, "experiment.path.duration=4.0",
                                 "experiment.path.times=[0.0,1.0,2.0,4.0]",
                                 "experiment.window=[2.2,4.0]", "experiment.guide.hold=[1.6,4.0]"]))


@pytest.mark.parametrize("override, field", [
    ("experiment.guide.normal=[1.0,1.0,0.0]", "experiment.guide.normal"),
    ("experiment.window=[6.0,20.0]", "experiment.window"),
    ("experiment.n_variations=0", "experiment.n_variations"),
    ("experiment.video.methods=[ALL-mask]", "experiment.video.methods"),
    ("experiment.methods=[ALL,LEARNED]", "experiment.methods"),
    ("experiment.path.times=[0.0,1.0]", "experiment.path.times"),
    ("experiment.ik.weights=[1.0,1.0]", "experiment.ik.weights"),
    ("experiment.variation.position_center=[0.02,0.0]", "experiment.variation.position_center"),
])
def test_cli_bad_task_overrides(override, field, tmp_path, monkeypatch, capsys):
  monkeypatch.chdir(tmp_path)
  monkeypatch.setattr(sys, "argv", ["mjx-musc", "experiment=wiping", override,
                                    "run.jax_cache_dir=null", "hydra/job_logging=none",
                                    "hydra/hydra_logging=none"])
  with pytest.raises(SystemExit) as info:
    cli.main()
  assert info.value.code == 2
  err = capsys.readouterr().err
  assert field in err and "Traceback" not in err
  assert not list(tmp_path.rglob("config.yaml"))


def test_task_methods_may_take_the_taught_or_original_reference_not_learned():
  """-T methods need only the teaching data, -O methods each variation's own original
  (rows 0 … V−1 of the task's rollouts), both of which the task protocol has; LEARNED's
  network is not loaded by the task protocol: refused, naming the key."""
  load_config(WIPING + ["experiment.methods=[ALL,ALL-T,ALL-O,NONE]"])
  load_config(WIPING + ["experiment.masked_methods=[ALL-O]", "experiment.masked_muscles=[biceps]"])
  with pytest.raises(ConfigError, match=r"experiment.methods: \['LEARNED'\] take their"):
    load_config(WIPING + ["experiment.methods=[ALL,LEARNED]"])
