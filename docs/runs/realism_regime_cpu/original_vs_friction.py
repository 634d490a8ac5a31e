"""The unpushed original motion at the realism regime's friction points (default MAE, limiter
off, C rollouts): how far its measured load-cell tensions are from CTRL's f_ref — the
reference of the paper's Δl_h and Δl_s — and its posture from θ_ref.

  python docs/runs/realism_regime_cpu/original_vs_friction.py   # from the project root
"""
import dataclasses
import json
import pathlib

import jax
import jax.numpy as jnp
import numpy as np

from mjx_musc import runtime

runtime.configure()
from mjx_musc.model import mae  # noqa: E402
from mjx_musc.protocol import teaching  # noqa: E402
from mjx_musc.runners.comparison import load_setup, teaching_pushes  # noqa: E402
from mjx_musc.runners.registry import load_config  # noqa: E402
from mjx_musc.sim import rollouts  # noqa: E402
from mjx_musc.sim.params import broadcast_params, sim_params  # noqa: E402

cfg = load_config(["experiment=realism_regime", "backend=c"])
setup = load_setup(cfg)
body, c = setup.body, cfg.experiment.ctrl
model = mae.mae_body_model(setup.loaded, body, setup.nominal, f_min=c.f_min, reg=c.reg,
                           iterations=c.iterations)
orig = jax.device_get(teaching.plan_original(body, model, setup.nominal, setup.theta_ref))
pushes, _ = teaching_pushes(cfg.experiment)
points = [(2, .05), (10, .05), (20, .05), (40, .05), (60, .05), (2, .5), (20, .5), (60, .5)]
out = []
for tf, jf in points:
  p = sim_params(body, cfg.controller,
                 dataclasses.replace(cfg.realism, tendon_friction=tf, joint_friction=jf))
  p = teaching.with_limiter(broadcast_params(p, 1), jnp.zeros(1))
  scen = teaching.motion_scenarios(orig, jnp.asarray(orig.l_ref)[None],
                                   jax.random.PRNGKey(0)[None], teaching.silent(pushes, 1))
  rec = rollouts.batch_rollout_chunks(body, p, scen, setup.spec, chunk=1,
                                      keep=("f", "theta", "tension"), backend="c")
  f = np.asarray(rec["f"][0], np.float64)  # (T, n) load cells
  d_f = np.abs(f - np.asarray(orig.f_ref))
  miss = np.rad2deg(np.linalg.norm(rec["theta"][0] - np.asarray(orig.theta_ref), axis=-1))
  row = {"tendon_friction_n": tf, "joint_friction_nm": jf,
         "f_orig_minus_f_ref_mean_n": float(d_f.mean()), "f_orig_minus_f_ref_max_n": float(d_f.max()),
         # what Δl_s = (f − f_ref)/K makes of it without any push, mm
         "delta_l_s_unpushed_mean_mm": float(d_f.mean() / cfg.controller.stiffness * 1e3),
         "ctrl_miss_mean_deg": float(miss.mean())}
  out.append(row)
  print(row, flush=True)
path = pathlib.Path(__file__).with_name("original_vs_friction.json")
path.write_text(json.dumps(out, indent=2))
print(f"-> {path}")
