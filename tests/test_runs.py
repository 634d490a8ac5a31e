"""Run directories: atomic writes, NPZ without pickle, COMPLETE/FAILED markers."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from mjx_musc import runs
from mjx_musc.runners import demo
from mjx_musc.errors import ConfigError
from mjx_musc.sim.simulate import Recording


def _snapshot(path) -> dict[str, tuple[int, bytes]]:
  return {str(p.relative_to(path)): (p.stat().st_mtime_ns, p.read_bytes())
          for p in sorted(path.rglob("*")) if p.is_file()}


def test_atomic_writes_replace_and_leave_no_temporaries(tmp_path):
  target = tmp_path / "sub" / "a.txt"
  runs.atomic_write_text(target, "one")
  runs.atomic_write_text(target, "two")
  assert target.read_text() == "two"
  assert [p.name for p in target.parent.iterdir()] == ["a.txt"]


def test_failed_write_keeps_the_old_file(tmp_path, monkeypatch):
  target = tmp_path / "a.txt"
  runs.atomic_write_text(target, "old")

  def boom(*args, **kwargs):
    raise OSError("disk full")

  monkeypatch.setattr(runs.os, "replace", boom)
  with pytest.raises(OSError, match="disk full"):
    runs.atomic_write_text(target, "new")
  assert target.read_text() == "old"
  assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_npz_plain_arrays_only(tmp_path):
  arrays = {"x": np.arange(6.0).reshape(2, 3), "names": np.array(["a", "bc"]),
            "k": np.zeros((2, 2), np.uint32)}
  path = runs.save_npz(tmp_path / "a.npz", arrays)
  back = runs.load_npz(path)
  assert set(back) == set(arrays)
  for k in arrays:
    np.testing.assert_array_equal(back[k], arrays[k])
  with np.load(path, allow_pickle=False) as f:  # readable without pickle
    assert f["names"].dtype.kind == "U"
  with pytest.raises(ValueError, match="object dtype"):
    runs.save_npz(tmp_path / "b.npz", {"bad": np.array([{"a": 1}], dtype=object)})
  assert not (tmp_path / "b.npz").exists()


def test_recording_round_trip(tmp_path):
  rng = np.random.default_rng(0)
  shapes = dict(l=(2, 3, 4), f=(2, 3, 4), tension=(2, 3, 4), delta_l_e=(2, 3, 4),
                theta=(2, 3, 5), qvel=(2, 3, 5), tendon_length=(2, 3, 4),
                site_pos=(2, 3, 1, 3), contact_force=(2, 3, 0), external_force=(2, 3, 3))
  rec = Recording(**{k: rng.normal(size=s).astype(np.float32) for k, s in shapes.items()})
  runs.save_npz(tmp_path / "recording.npz", {k: getattr(rec, k) for k in shapes})
  back = demo.load_recording(tmp_path)
  for k in shapes:
    np.testing.assert_array_equal(getattr(back, k), getattr(rec, k))
  runs.save_npz(tmp_path / "other.npz", {"x": np.zeros(2)})
  with pytest.raises(ValueError, match="not a recording"):
    demo.load_recording(tmp_path / "other.npz")


def test_json_and_csv(tmp_path):
  runs.write_json(tmp_path / "m.json", {"a": np.float32(1.5), "b": float("nan"),
                                         "c": np.arange(3), "d": np.bool_(True)})
  assert json.loads((tmp_path / "m.json").read_text()) == {"a": 1.5, "b": None,
                                                           "c": [0, 1, 2], "d": True}
  runs.write_csv(tmp_path / "s.csv", [{"i": 0, "x": 1.25, "n": "biceps"},
                                      {"i": 1, "x": float("inf"), "n": "triceps"}])
  assert (tmp_path / "s.csv").read_text().splitlines() == ["i,x,n", "0,1.25,biceps",
                                                           "1,,triceps"]


def test_versions_lists_the_stack():
  v = runs.versions()
  for key in ("python", "jax", "jaxlib", "mujoco", "mujoco-mjx", "flax", "optax", "numpy",
              "device"):
    assert v[key], key
  json.dumps(v)


def test_default_run_dirs_are_fresh(tmp_path):
  a = runs.prepare_run_dir(None, root=tmp_path / "runs", experiment="demo")
  b = runs.prepare_run_dir(None, root=tmp_path / "runs", experiment="demo")
  assert a != b and a.parent == b.parent == tmp_path / "runs" / "demo"
  assert a.is_dir() and b.is_dir() and not any(a.iterdir())


def test_completed_run_is_never_overwritten(tmp_path):
  path = tmp_path / "run"
  with runs.RunDir.create(path, root=tmp_path, experiment="demo") as run:
    run.write_text("config.yaml", "a: 1\n")
    run.write_json("metrics.json", {"x": 1})
  assert runs.is_complete(path) and not (path / runs.FAILED).exists()
  before = _snapshot(path)
  with pytest.raises(runs.RunDirError, match=r"run\.dir: .* holds a completed run"):
    runs.RunDir.create(path, root=tmp_path, experiment="demo")
  assert issubclass(runs.RunDirError, ConfigError)
  with pytest.raises(runs.RunDirError, match="finished"):
    run.write_text("config.yaml", "b: 2\n")
  assert _snapshot(path) == before


def test_failed_run_never_looks_complete_and_is_reusable(tmp_path):
  path = tmp_path / "run"
  with pytest.raises(RuntimeError, match="boom"):
    with runs.RunDir.create(path, root=tmp_path, experiment="demo") as run:
      run.write_text("config.yaml", "a: 1\n")
      raise RuntimeError("boom")
  assert not runs.is_complete(path)
  assert "boom" in (path / runs.FAILED).read_text()
  assert list(runs.iter_runs(tmp_path, complete_only=True)) == []
  # A failed run's directory is emptied and reused.
  with runs.RunDir.create(path, root=tmp_path, experiment="demo") as run:
    assert not any(path.iterdir())
    run.write_text("config.yaml", "a: 2\n")
  assert runs.is_complete(path) and not (path / runs.FAILED).exists()


def test_refuses_foreign_and_unfinished_directories(tmp_path):
  foreign = tmp_path / "foreign"
  foreign.mkdir()
  (foreign / "thesis.tex").write_text("precious")
  with pytest.raises(runs.RunDirError, match="not an mjx_musc run"):
    runs.prepare_run_dir(foreign, root=tmp_path, experiment="demo")
  unfinished = tmp_path / "unfinished"
  unfinished.mkdir()
  (unfinished / "config.yaml").write_text("a: 1\n")
  with pytest.raises(runs.RunDirError, match="unfinished run"):
    runs.prepare_run_dir(unfinished, root=tmp_path, experiment="demo")
  a_file = tmp_path / "file"
  a_file.write_text("x")
  with pytest.raises(runs.RunDirError, match="not a directory"):
    runs.prepare_run_dir(a_file, root=tmp_path, experiment="demo")
  assert (foreign / "thesis.tex").read_text() == "precious"
  empty = tmp_path / "empty"
  empty.mkdir()
  assert runs.prepare_run_dir(empty, root=tmp_path, experiment="demo") == empty


def test_interrupt_marks_failed(tmp_path):
  path = tmp_path / "run"
  with pytest.raises(KeyboardInterrupt):
    with runs.RunDir.create(path, root=tmp_path, experiment="demo"):
      raise KeyboardInterrupt
  assert "interrupted" in (path / runs.FAILED).read_text()
  assert not runs.is_complete(path)


def test_metadata_files(tmp_path):
  with runs.RunDir.create(tmp_path / "r", root=tmp_path, experiment="demo") as run:
    run.write_metadata("a: 1\n", 7, ["experiment.seed=7"])
  names = sorted(os.listdir(tmp_path / "r"))
  assert names == ["COMPLETE", "config.yaml", "overrides.yaml", "seed", "versions.json"]
  assert (tmp_path / "r" / "seed").read_text() == "7\n"
