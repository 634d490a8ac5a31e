"""Static state is hashed by value, arrays are traced (docs/design.md §6.3).

A :class:`~mjx_musc.sim.body.Body` and a :class:`~mjx_musc.model.body_model.BodyModel`
are pytrees: their static part (the body's spec, the model's kind and CTRL settings) is
compared by value, their arrays (the MJX model, the nominal constants, the MAE's
weights) are traced. So loading the same body twice compiles every program once, and
bodies or models that differ only in array values share a program and still give their
own results.

The rollouts have test_simulate.py's shapes (3 scenarios, 2 keyframes), so the suite's
persistent cache compiles them once.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from mujoco import mjx

import mjx_musc as mm
from mjx_musc.model import body_model, datasets, mae, scenarios
from mjx_musc.protocol import compensation, ik, teaching
from mjx_musc.sim import simulate
from mjx_musc.sim.body import BodyConfig

TINY_NET = mae.MAEConfig(hidden_sizes=(8,))
#: The jitted programs these tests run, besides the rollouts.
PROGRAMS = {"posture commands": scenarios._posture_commands_chunk,
            "start postures": scenarios._full_qpos_rows,
            "analytic lengths": datasets._static_lengths,
            "body-model CTRL": body_model._ctrl_chunk,
            "compensation terms": teaching._terms_jit,
            "IK": ik._solve_path}


@contextlib.contextmanager
def lowered_programs():
  """The names of the programs JAX lowers (traces to a new MLIR module) in the block."""
  names: list[str] = []

  def listen(event: str, duration: float, **kw) -> None:
    if event == "/jax/core/compile/jaxpr_to_mlir_module_duration":
      names.append(str(kw.get("fun_name")))

  jax.monitoring.register_event_duration_secs_listener(listen)
  try:
    yield names
  finally:
    jax.monitoring.unregister_event_duration_listener(listen)


def program_counts() -> dict[str, int]:
  """Compiled entries of every program of :data:`PROGRAMS` and of the rollouts."""
  counts = {name: fn._cache_size() for name, fn in PROGRAMS.items()}
  counts["rollouts"] = simulate.rollout_programs_compiled()
  return counts


def tiny_mae(body, nominal, scale: float = 1.0) -> mae.MAEModel:
  """An untrained MAE, its weights times ``scale`` (other values, the same config)."""
  ds = datasets.analytic_samples(body, nominal, n_samples=32, seed=0)
  net = mae.init_model(TINY_NET, mae.fit_normalizer(ds), n_joints=ds.n_joints,
                       n_muscles=ds.n_muscles)
  return net.replace(params=jax.tree.map(lambda w: scale * w, net.params))


def run_everything(body) -> dict[str, np.ndarray]:
  """Scenario building, a rollout, both body models' CTRL, the terms and IK on ``body``."""
  params = mm.sim_params(body)
  nominal = mm.sim_params(body, realism=mm.RealismConfig(enabled=False))
  sc = scenarios.random_push_scenarios(jax.random.PRNGKey(3), body, params, 3, 2,
                                       max_force=40.0)
  spec = mm.rollout_spec(body, 2)
  rec = simulate.batch_rollout(body.mjx_model, simulate.initial_data(body),
                               mm.broadcast_params(params, 3), sc, spec)
  thetas = sc.qpos0[:, np.asarray(body.spec.qpos_adr)]
  # The comparison's CTRL settings (reg 1e-8, its config's default): the suite's programs.
  exact = body_model.exact_body_model(body, nominal, reg=1e-8).ctrl(thetas)
  model = mae.mae_body_model(tiny_mae(body, nominal), body, nominal)
  learned = model.ctrl(thetas)
  f = jnp.broadcast_to(learned.f_ref, (2,) + learned.f_ref.shape)
  original = teaching.Original(theta_ref=thetas, l_ref=learned.l_ref, f_ref=learned.f_ref,
                               qpos0=sc.qpos0[0], l0=learned.l_ref[0])
  rep = teaching.reproduction_commands(compensation.get_methods(["ALL"]), model, nominal,
                                       original, learned.l_ref + 1e-3 * (f - 30.0) / 30.0,
                                       f + 5.0, jnp.zeros_like(f))
  path = ik.solve_ik(body, np.asarray([[[0.3, -0.2, 0.1]], [[0.3, -0.15, 0.1]]]),
                     sites=["hand"], iterations=5)
  out = {"scenario": sc, "rollout": rec, "exact": exact, "mae": learned, "terms": rep,
         "ik": path.theta}
  return {f"{k}{jax.tree_util.keystr(p)}": np.asarray(v)
          for k, tree in out.items() for p, v in jax.tree_util.tree_leaves_with_path(tree)}


def test_loading_the_same_body_twice_compiles_each_program_once():
  first, second = mm.load_body(), mm.load_body()
  assert first is not second and first.mj_model is not second.mj_model
  assert jax.tree_util.tree_structure(first) == jax.tree_util.tree_structure(second)
  before = program_counts()
  out_first = run_everything(first)
  once = program_counts()
  # One program each (CTRL: one per kind, exact and MAE; the rollouts: batch_rollout's).
  want = {k: 2 if k == "body-model CTRL" else 1 for k in once}
  assert {k: once[k] - before[k] for k in once} == want, (before, once)
  with lowered_programs() as lowered:
    out_second = run_everything(second)
  assert lowered == [], lowered  # nothing traced or compiled again, not even small ops
  assert program_counts() == once
  for key, value in out_first.items():  # the same programs: the same numbers
    np.testing.assert_array_equal(out_second[key], value, err_msg=key)


def test_other_array_values_share_programs_and_keep_their_results(body, exact_params):
  """A heavier arm (other MJX model arrays), other elastic constants, other MAE weights:
  the same programs, each with its own numbers (nothing baked in)."""
  heavy_mj = copy.deepcopy(body.mj_model)
  heavy_mj.body_mass[:] *= 1.5
  heavy = dataclasses.replace(body, mj_model=heavy_mj, mjx_model=mjx.put_model(heavy_mj))
  stiff = mm.load_body(BodyConfig(unit_overrides={"biceps": {"grommet_k1": 3e4}}))
  assert heavy.spec == stiff.spec == body.spec
  nominal = lambda b: mm.sim_params(b, realism=mm.RealismConfig(enabled=False))
  thetas = scenarios.random_postures(jax.random.PRNGKey(0), body, 3)
  sc = scenarios.random_push_scenarios(jax.random.PRNGKey(3), body, mm.sim_params(body), 3, 2,
                                       max_force=40.0)
  spec = mm.rollout_spec(body, 2)
  # reg 1e-8 as in run_everything: the program the first test compiled.
  ctrl = lambda b: body_model.exact_body_model(b, nominal(b), reg=1e-8).ctrl(thetas)
  learned = lambda scale: mae.mae_body_model(tiny_mae(body, exact_params, scale), body,
                                             exact_params).ctrl(thetas)
  rollout = lambda b: simulate.batch_rollout(b.mjx_model, simulate.initial_data(b),
                                             mm.broadcast_params(mm.sim_params(b), 3), sc,
                                             spec).theta
  reference = ctrl(body), learned(1.0), rollout(body)
  counts = program_counts()
  others = ctrl(heavy), ctrl(stiff), learned(1.5), rollout(heavy)
  assert program_counts() == counts  # no new program for new values
  # Their own numbers: gravity of the heavy arm, the stiffer biceps' elongation, the weights.
  (nom, mae0, theta), (heavy_ctrl, stiff_ctrl, mae1, theta_heavy) = reference, others
  np.testing.assert_allclose(np.asarray(heavy_ctrl.tau), 1.5 * np.asarray(nom.tau),
                             rtol=1e-4, atol=1e-5)
  biceps = body.spec.muscle_names.index("biceps")
  l_nom, l_stiff = np.asarray(nom.l_ref), np.asarray(stiff_ctrl.l_ref)
  assert np.all(l_stiff[:, biceps] != l_nom[:, biceps])
  np.testing.assert_array_equal(np.delete(l_stiff, biceps, 1), np.delete(l_nom, biceps, 1))
  assert not np.allclose(np.asarray(mae1.l_ref), np.asarray(mae0.l_ref))
  assert not np.allclose(np.asarray(theta_heavy), np.asarray(theta))


def test_body_is_a_pytree_whose_host_fields_are_out_of_reach_under_jit(body):
  leaves, tree = jax.tree_util.tree_flatten(body)
  assert len(leaves) == len(jax.tree_util.tree_leaves(body.mjx_model))
  again = jax.tree_util.tree_unflatten(tree, leaves)  # outside jit: a whole body
  assert again.mj_model is body.mj_model and again.config is body.config
  assert again.unit is body.unit and again.spec == body.spec
  with pytest.raises(TypeError, match="unhashable"):
    hash(body)
  with pytest.raises(ValueError, match="[Nn]on-hashable static"):
    jax.jit(lambda b: b.mjx_model.qpos0, static_argnames="b")(b=body)
  with pytest.raises(TypeError, match=r"Body.mj_model is host data, not available where "
                                      r"the body is traced"):
    jax.jit(lambda b: b.mj_model.qpos0)(body)
  with pytest.raises(TypeError, match=r"Body.unit is host data"):
    jax.jit(lambda b: b.unit["damping"])(body)
  n = jax.jit(lambda b: b.n_muscles + 0 * b.mjx_model.qpos0[0])(body)  # the spec is static
  assert int(n) == body.n_muscles


def test_body_model_is_a_pytree_of_its_arrays(body, exact_params):
  exact = body_model.exact_body_model(body, exact_params)
  leaves = jax.tree_util.tree_leaves(exact)
  assert len(leaves) == len(jax.tree_util.tree_leaves((body, exact_params)))
  assert all(isinstance(x, (jax.Array, np.ndarray)) for x in leaves)
  net = tiny_mae(body, exact_params)
  learned = mae.mae_body_model(net, body, exact_params)
  assert len(jax.tree_util.tree_leaves(learned)) == len(leaves) + len(
      jax.tree_util.tree_leaves(net))
  # The kind and CTRL's settings are static: in the structure, not among the leaves.
  structure = jax.tree_util.tree_structure
  assert structure(exact) == structure(body_model.exact_body_model(mm.load_body(),
                                                                   exact_params))
  assert structure(exact) != structure(body_model.exact_body_model(body, exact_params,
                                                                   iterations=10))
  assert structure(exact).num_leaves != structure(learned).num_leaves
  assert (exact.kind, learned.kind) == ("exact", "mae")
  assert exact.stiffness is exact_params.stiffness
