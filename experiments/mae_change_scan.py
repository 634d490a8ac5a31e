"""Which change of the arm matters to CTRL: closed-loop CTRL before any online update.

  python experiments/mae_change_scan.py RUN_DIR [--levels 0.2 0.3 ...] [--muscles biceps ...]

``RUN_DIR`` is a complete ``mjx-musc experiment=mae`` run (its ``checkpoint/`` and
``config.yaml``). For every level, every elastic element is that much softer; for every
muscle, that muscle's element alone is ``--softening`` softer. Each change is measured as the
online stage measures it (:func:`mjx_musc.runners.mae_online.closed_loop_ctrl`: the same 100
targets, ``seed + 4``, as the nominal arm): CTRL through the run's MAE, through the exact
changed body and through the exact nominal body, and the MAE's ratio to the nominal arm.
Writes ``RUN_DIR/change_scan.json`` and prints a table. docs/mae.md quotes its output; the
level ``online.elastic_degradation`` defaults to is the least level of the scan at which
the ratio reaches 1.5.
"""

import argparse
import json
import pathlib
import sys


def main(argv: list[str]) -> None:
  p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  p.add_argument("run_dir", type=pathlib.Path)
  p.add_argument("--levels", type=float, nargs="*",
                 default=[0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9])
  p.add_argument("--muscles", nargs="*", default=["biceps", "triceps_long", "brachialis",
                                                  "deltoid_ant", "pectoralis", "supraspinatus"])
  p.add_argument("--softening", type=float, default=0.4)
  args = p.parse_args(argv)

  from mjx_musc import runtime
  runtime.configure()
  import numpy as np

  from mjx_musc.errors import ConfigError
  from mjx_musc.model import body_model, mae
  from mjx_musc.runners.mae_online import closed_loop_ctrl
  from mjx_musc.runners.registry import load_run_config
  from mjx_musc.sim import rollouts
  from mjx_musc.sim.body import load_body
  from mjx_musc.sim.params import RealismConfig, sim_params

  try:
    cfg = load_run_config(args.run_dir)
    body = load_body(cfg.body)
    model = mae.load_mae(args.run_dir / "checkpoint", body=body)
  except ConfigError as e:
    print(f"mae_change_scan: {e}", file=sys.stderr)
    raise SystemExit(2) from None
  exp, c = cfg.experiment, cfg.experiment.ctrl
  backend = rollouts.resolve_backend(cfg.backend)
  params = sim_params(body, cfg.controller, cfg.realism)
  nominal = sim_params(body, cfg.controller, RealismConfig(enabled=False))
  names = list(body.spec.muscle_names)
  for m in args.muscles:
    if m not in names:
      print(f"mae_change_scan: --muscles: {m!r} is not a muscle of the body ({names})",
            file=sys.stderr)
      raise SystemExit(2)
  scaled = lambda q, s: q.replace(muscle=q.muscle.replace(stiffness_scale=np.asarray(s, np.float32)))
  exact = lambda q: body_model.exact_body_model(body, q, f_min=c.f_min, reg=c.reg,
                                                iterations=c.iterations)
  err = lambda m, q: closed_loop_ctrl(m, body, q, nominal, c, seed=exp.seed + 4,
                                      controller=cfg.controller, backend=backend)[0][
                                          "theta_err_mean_deg"]
  out = {"run": str(args.run_dir), "ctrl_nominal_deg": err(model, params), "changes": []}
  print(f"nominal arm: CTRL {out['ctrl_nominal_deg']:.3f}° through the MAE")
  cases = [("every element", lv, np.full(len(names), 1 - lv)) for lv in args.levels]
  for m in args.muscles:
    scale = np.ones(len(names))
    scale[names.index(m)] = 1 - args.softening
    cases.append((m, args.softening, scale))
  for who, level, scale in cases:
    row = {"muscles": who, "softening": level,
           "ctrl_mae_deg": err(model, scaled(params, scale)),
           "ctrl_exact_changed_deg": err(exact(scaled(nominal, scale)), scaled(params, scale)),
           "ctrl_exact_nominal_deg": err(exact(nominal), scaled(params, scale))}
    row["ratio_to_nominal"] = row["ctrl_mae_deg"] / out["ctrl_nominal_deg"]
    out["changes"].append(row)
    print(f"{who:>14} {level:4.0%} softer: CTRL {row['ctrl_mae_deg']:.3f}° "
          f"({row['ratio_to_nominal']:.2f}×), exact changed body "
          f"{row['ctrl_exact_changed_deg']:.3f}°, exact nominal body "
          f"{row['ctrl_exact_nominal_deg']:.3f}°", flush=True)
  (args.run_dir / "change_scan.json").write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
  main(sys.argv[1:])
