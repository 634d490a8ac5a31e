"""Config schemas: strict conversion, messages naming the key, YAML ↔ dataclass defaults."""

from __future__ import annotations

import dataclasses
import typing

import pytest
from omegaconf import OmegaConf

from mjx_musc.errors import ConfigError
from mjx_musc.runners.comparison import ComparisonRunConfig
from mjx_musc.runners.demo import DemoConfig, DemoExperimentConfig
from mjx_musc.runners.mae import MAERunConfig
from mjx_musc.runners.registry import (CONFIG_DIR, EXPERIMENTS, check_override_keys, compose,
                                       experiment_kind, load_config, parse_config)
from mjx_musc.runners.sweep import SweepRunConfig, sweep_axes
from mjx_musc.schema import to_dataclass, to_yaml
from mjx_musc.sim.body import BodyConfig
from mjx_musc.sim.params import ControllerConfig


def test_defaults_and_nesting():
  cfg = to_dataclass(DemoConfig, {"controller": {"limiter": {"enabled": True}},
                                  "experiment": {"n_scenarios": 3}})
  assert cfg.controller.limiter.enabled is True
  assert cfg.controller.limiter.f_max == 100.0  # default kept
  assert cfg.experiment.n_scenarios == 3 and cfg.experiment.n_keyframes == 50
  assert isinstance(cfg.body, BodyConfig)
  assert to_dataclass(DemoConfig, None) == DemoConfig()


def test_unknown_key_names_full_key_and_suggests():
  with pytest.raises(ConfigError, match=r"controller\.limiter\.f_maxx: unknown key; did you "
                     r"mean 'f_max'"):
    to_dataclass(DemoConfig, {"controller": {"limiter": {"f_maxx": 1.0}}})
  with pytest.raises(ConfigError, match=r"^bodyy: unknown key; did you mean 'body'"):
    to_dataclass(DemoConfig, {"bodyy": {}})


@pytest.mark.parametrize("node, match", [
    ({"experiment": {"n_scenarios": "abc"}}, r"experiment\.n_scenarios: expected an int, got str"),
    ({"experiment": {"n_scenarios": 2.5}}, r"experiment\.n_scenarios: expected an int"),
    ({"experiment": {"n_scenarios": True}}, r"experiment\.n_scenarios: expected an int"),
    ({"controller": {"stiffness": "stiff"}}, r"controller\.stiffness: expected a number"),
    ({"controller": {"limiter": {"enabled": 1}}}, r"controller\.limiter\.enabled: expected a bool"),
    ({"body": {"mjcf": None}}, r"body\.mjcf: must not be null"),
    ({"body": {"record_sites": ["hand", 3]}}, r"body\.record_sites\[1\]: expected a string"),
    ({"body": {"record_sites": "hand"}}, r"body\.record_sites: expected a list"),
    ({"body": {"unit_overrides": {"biceps": {"damping": "x"}}}},
     r"body\.unit_overrides\.biceps\.damping: expected a number"),
    ({"body": {"unit": 5}}, r"body\.unit: expected a mapping"),
])
def test_wrong_types_name_the_key(node, match):
  with pytest.raises(ConfigError, match=match):
    to_dataclass(DemoConfig, node)


def test_ints_are_accepted_as_floats_and_optionals():
  cfg = to_dataclass(ControllerConfig, {"stiffness": 40000, "f_bias": 5}, "controller")
  assert cfg.stiffness == 40000.0 and isinstance(cfg.stiffness, float)
  body = to_dataclass(BodyConfig, {"muscles": ["biceps"], "posture_range": {"x": [0, 1]}}, "body")
  assert body.muscles == ["biceps"] and body.posture_range == {"x": [0.0, 1.0]}


def test_omegaconf_nodes_and_missing_values():
  node = OmegaConf.create({"experiment": {"n_scenarios": "${experiment.n_keyframes}",
                                          "n_keyframes": 7}})
  assert to_dataclass(DemoConfig, node).experiment.n_scenarios == 7
  missing = OmegaConf.create({"experiment": {"n_scenarios": "???"}})
  with pytest.raises(ConfigError, match=r"experiment\.n_scenarios"):
    to_dataclass(DemoConfig, missing)


@pytest.mark.parametrize("override, match", [
    ("experiment.n_scenarios=0", r"experiment\.n_scenarios must be > 0, got 0"),
    ("experiment.n_keyframes=-1", r"experiment\.n_keyframes must be > 0"),
    ("experiment.n_pushes=0", r"experiment\.n_pushes must be > 0"),
    ("experiment.max_force=-5", r"experiment\.max_force must be >= 0"),
    ("experiment.push_duration=[2.0,1.0]", r"experiment\.push_duration"),
    ("experiment.name=a/b", r"experiment\.name"),
    ("backend=gpu", r"backend must be one of mjx, c, auto, got 'gpu'"),
    ("+experiment.n_scenarioz=3", r"experiment\.n_scenarioz: unknown key; did you mean "
     r"'n_scenarios'"),
])
def test_validation_of_composed_config(override, match):
  with pytest.raises(ConfigError, match=match):
    load_config(["experiment=demo", override])


def test_hydra_errors_become_config_errors():
  with pytest.raises(ConfigError, match="n_scenarioz"):
    load_config(["experiment=demo", "experiment.n_scenarioz=3"])
  with pytest.raises(ConfigError, match="n_teachingz"):
    load_config(["experiment.n_teachingz=3"])
  with pytest.raises(ConfigError, match="arm_boxx"):
    load_config(["body=arm_boxx"])


def test_override_keys_checked_with_suggestions():
  check_override_keys(["experiment=demo", "experiment.n_scenarios=4", "body=arm_box", "-m", "--cfg", "job",
                       "hydra.verbose=true", "+foo=1", "body.unit_overrides.biceps.damping=3",
                       "body.unit.damping=3", "run.dir=x"])
  with pytest.raises(ConfigError, match=r"^experiment\.n_scenarioz: unknown key; did you mean "
                     r"'n_scenarios'"):
    check_override_keys(["experiment=demo", "experiment.n_scenarioz=4"])
  with pytest.raises(ConfigError, match=r"^experiment\.n_teachingz: unknown key; did you mean "
                     r"'n_teachings'"):
    check_override_keys(["experiment.n_teachingz=4"])  # the default experiment
  with pytest.raises(ConfigError, match=r"^body\.unit\.dampin: unknown key; did you mean "
                     r"'damping'"):
    check_override_keys(["body.unit.dampin=4"])
  with pytest.raises(ConfigError, match=r"^realsm: unknown key; did you mean 'realism'"):
    check_override_keys(["realsm.enabled=false"])


def test_presets_and_their_group_choices():
  # experiment=regime takes its kind (sweep) from its defaults: its keys are checked too
  check_override_keys(["experiment=regime", "experiment.n_teachings=8",
                       "body_model=exact", "-m", "body_model=mae_pushes,mae_no_pushes,exact"])
  with pytest.raises(ConfigError, match=r"^experiment\.n_teachingz: unknown key"):
    check_override_keys(["experiment=regime", "experiment.n_teachingz=8"])
  with pytest.raises(ConfigError, match=r"^body_model=mae_pushe: no such option; did you mean "
                     r"'mae_pushes'"):
    check_override_keys(["body_model=exact,mae_pushe"])
  with pytest.raises(ConfigError, match=r"^body=arm_bx: no such option.*arm_box"):
    check_override_keys(["body=arm_bx"])
  cfg = load_config(["experiment=regime", "body_model=mae_no_pushes"])
  assert cfg.experiment.kind == "sweep" and cfg.experiment.name == "regime"
  assert cfg.experiment.body_model == "mae"
  assert cfg.experiment.mae.data.no_force_fraction == 1.0
  assert sweep_axes(cfg.experiment.axes) == {  # the sweep's default axes replaced, not merged
      "controller.stiffness": [5e4, 1e4],
      "experiment.teaching.force_scale": [0.0, 0.5, 1.0, 2.0, 4.0]}
  assert load_config(["body_model=mae_pushes"]).experiment.mae.data.max_force == 160.0
  assert load_config(["body_model=exact"]).experiment.body_model == "exact"


def _keys(tp: typing.Any) -> dict[str, typing.Any]:
  """Nested key tree of a dataclass schema (free-form mappings are leaves)."""
  hints = typing.get_type_hints(tp)
  return {f.name: _keys(hints[f.name]) if dataclasses.is_dataclass(hints[f.name]) else None
          for f in dataclasses.fields(tp)}


def _raw_keys(node: typing.Any, schema: dict[str, typing.Any]) -> dict[str, typing.Any]:
  return {k: _raw_keys(node[k], schema[k]) if isinstance(schema.get(k), dict) else None
          for k in node}


@pytest.mark.parametrize("overrides", [
    [], ["body=arm_box"], ["body=arm_whiteboard"], ["realism=off"], ["controller=limiter"],
    ["experiment=mae"], ["experiment=demo"], ["experiment=comparison"], ["experiment=sweep"],
    ["experiment=regime"], ["experiment=wiping"], ["experiment=wiping_miss"],
    ["experiment=drawing"]])
def test_every_yaml_lists_every_schema_key(overrides):
  """Plain ``key=value`` overrides need the key in the YAML (Hydra's struct mode)."""
  raw = compose(overrides)
  schema = _keys(EXPERIMENTS[experiment_kind(raw)].schema)
  assert _raw_keys(raw, schema) == schema
  parse_config(raw)


def test_yaml_defaults_equal_dataclass_defaults():
  cfg = load_config(["run.jax_cache_dir=null"])
  assert cfg == ComparisonRunConfig()  # the main job
  assert load_config(["experiment=demo", "run.jax_cache_dir=null"]) == DemoConfig()
  assert load_config(["experiment=mae", "run.jax_cache_dir=null"]) == MAERunConfig()
  assert load_config(["experiment=sweep", "run.jax_cache_dir=null"]) == SweepRunConfig()
  assert load_config(["realism=off"]).realism.enabled is False
  limiter = load_config(["controller=limiter"]).controller.limiter
  assert limiter.enabled is True and limiter.f_max == 100.0
  box = load_config(["body=arm_box"]).body
  assert box.mjcf == "arm_box" and box.contact_geoms == ["box"]
  board = load_config(["body=arm_whiteboard"]).body
  assert board.mjcf == "arm_whiteboard" and "pen_tip" in board.record_sites


def test_yaml_round_trip():
  cfg = load_config(["experiment=demo", "experiment.n_scenarios=3",
                     "body.muscles=[biceps,triceps_long]"])
  again = parse_config(OmegaConf.create(to_yaml(cfg)))
  assert again == cfg
  assert again.experiment == DemoExperimentConfig(n_scenarios=3)


def test_config_dir_is_in_the_checkout():
  assert (CONFIG_DIR / "config.yaml").is_file()
  for group, option in [("body", "arm"), ("body", "arm_box"), ("body", "arm_whiteboard"),
                        ("controller", "default"), ("realism", "default"), ("realism", "off"),
                        ("experiment", "demo"), ("experiment", "mae"),
                        ("experiment", "comparison")]:
    assert (CONFIG_DIR / group / f"{option}.yaml").is_file()


def test_jax_cache_dir_from_environment(monkeypatch):
  monkeypatch.setenv("MJX_MUSC_JAX_CACHE", "/tmp/somewhere")
  assert load_config().run.jax_cache_dir == "/tmp/somewhere"
  monkeypatch.delenv("MJX_MUSC_JAX_CACHE")
  assert load_config().run.jax_cache_dir == "~/.cache/mjx_musc/jax"


def test_task_yamls_compose_their_scenes():
  from mjx_musc.runners.tasks import TaskExperimentConfig

  wiping = load_config(["experiment=wiping"])
  assert wiping.experiment == TaskExperimentConfig()  # the schema's defaults are wiping's
  assert wiping.body.mjcf == "arm_box" and wiping.body.force_site == "hand"
  drawing = load_config(["experiment=drawing"])
  assert drawing.body.mjcf == "arm_whiteboard" and drawing.body.force_site == "pen_tip"
  e = drawing.experiment
  assert e.kind == "drawing" and e.limiter and e.f_max == 200.0 and e.guide.shape == "circle"
  assert e.masked_methods == ["ALL"] and e.mae == wiping.experiment.mae
  assert load_config(["experiment=drawing", "body=arm"]).body.mjcf == "arm"  # CLI wins
