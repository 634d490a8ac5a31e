"""The least nominal-arm EST error of a body model that is right about the changed arm.

  python experiments/mae_est_floor.py [--samples 2000] [--seed 11]

For each change of the online stage (``experiment.online`` defaults: every elastic element
``elastic_degradation`` softer; ``fault_muscle``'s element ``fault_softening`` softer), the
exact body model of the *changed* arm (:func:`mjx_musc.model.body_model.analytic_h_theta`
with the changed elements) estimates θ from samples of the *nominal* arm's static relation
``l = L(θ) − g⁻¹(f)`` (θ uniform in the posture range, f uniform in 20–150 N, the range the
arm's rollouts visit). Its mean |θ_est − θ| is what any model that has learnt the change
must err on the old arm's data: docs/mae.md compares it with the online update's rise of
nominal-arm EST.
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import numpy as np

from mjx_musc import runtime


def main(argv: list[str] | None = None) -> None:
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("--samples", type=int, default=2000)
  p.add_argument("--seed", type=int, default=11)
  args = p.parse_args(argv)
  runtime.configure()
  import mjx_musc as mm
  from mjx_musc.model import body_model, datasets
  from mjx_musc.model.mae_training import MAEOnlineConfig
  from mjx_musc.runners import mae_online

  body = mm.load_body()
  nominal = mm.sim_params(body, realism=mm.RealismConfig(enabled=False))
  ds = datasets.analytic_samples(body, nominal, n_samples=args.samples, seed=args.seed,
                                 f_range=(20.0, 150.0))
  f, l = jnp.asarray(ds.f), jnp.asarray(ds.l)
  for change in mae_online.arm_changes(body, MAEOnlineConfig()):
    changed = mae_online._with_scale(nominal, change.stiffness_scale)
    for what, params in (("nominal body", nominal), ("changed body", changed)):
      est = np.asarray(jax.jit(body_model.analytic_h_theta(body, params))(f, l))
      err = np.rad2deg(np.abs(est - ds.theta)).mean()
      print(f"{change.what}: exact {what} on the nominal arm's samples: EST {err:.3f}°")


if __name__ == "__main__":
  main()
