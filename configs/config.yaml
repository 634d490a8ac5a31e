# Root config of `mjx-musc` (schema: mjx_musc.runners.registry.EXPERIMENTS[experiment.kind]).
# Compose with groups, override any key on the command line:
#   mjx-musc experiment.n_teachings=64 realism=off run.dir=runs/try1
defaults:
  - body: arm
  - controller: default
  - realism: default
  - experiment: comparison
  # body_model=mae_pushes|mae_no_pushes|exact: presets of experiment.body_model and the
  # MAE's training data (configs/body_model/), e.g. the regime study's jobs
  - body_model: null
  - _self_
  # Hydra logs to the terminal only: no <job>.log file in the working directory.
  - override hydra/job_logging: quiet

# The engine of every forward rollout: mjx (MuJoCo MJX under JAX: the GPU path), c (C
# MuJoCo stepped on every CPU core, the same muscle law in NumPy; equal to mjx within the
# tolerances of tests/test_reference.py) or auto: c where JAX runs on the CPU, else mjx.
# Gradients (ORACLE, the MAE's tension solve) always run in JAX.
backend: auto

run:
  # null: a fresh runs/<experiment.name>/<timestamp>; a given directory must not hold a
  # completed run (its COMPLETE marker), else the run stops before writing anything.
  dir: null
  root: runs
  # JAX persistent compilation cache (reruns of the same shapes compile much faster);
  # null turns it off.
  jax_cache_dir: ${oc.env:MJX_MUSC_JAX_CACHE,'~/.cache/mjx_musc/jax'}
  # true: rerun into run.dir: a completed run there is skipped ("skipped: ... is
  # complete") if it is the same run (its config.yaml equals this one outside run:;
  # another run there is an error), a partial one (killed, FAILED) is emptied and rerun.
  # Resume an interrupted sweep with the same command, its hydra.sweep.dir and this:
  #   mjx-musc -m experiment.seed=0,1,2 hydra.sweep.dir=runs/multirun/s1 run.resume=true
  # (only once no job of that sweep is still running).
  resume: false
  # What a failed physics check does (mjx_musc.report.sanity: muscles without force, tensions at
  # the motor limit, an arm that neither holds nor follows its commands): fail stops the
  # run (exit 3, FAILED); warn prints it, keeps it in metrics.json and goes on.
  physics_check: fail

hydra:
  # The run directory is made by mjx_musc.runs, not by Hydra: Hydra writes nothing to
  # the working directory (no outputs/, no .hydra/, no log file).
  run:
    dir: .
  output_subdir: null
  job:
    name: mjx-musc
    chdir: false
  help:
    app_name: mjx-musc
    header: |
      mjx-musc: experiments with a tendon-driven musculoskeletal arm in MuJoCo MJX.
      experiment=comparison (default): the paper's comparison of the nine
        compensation methods over many simulated teachings (trains the MAE first);
      experiment=mae: collect data, train the Musculoskeletal AutoEncoder, EST/CTRL;
      experiment=wiping / experiment=drawing: the paper's task experiments (IK plan,
        teaching by an impedance hand, every method, contact and trace metrics);
      experiment=sweep: the comparison over a grid of parameters in one program;
      experiment=demo: random postures held under random pushes.
      Outputs go to run.dir, or to a fresh <run.root>/<experiment.name>/<timestamp>;
      Hydra writes nothing else.
    footer: |
      Examples:
        mjx-musc experiment.n_teachings=4096 experiment.batch_size=16384
        mjx-musc experiment.mae.checkpoint=runs/mae/<timestamp>/checkpoint
        mjx-musc experiment.body_model=exact realism=off
        mjx-musc -m experiment.seed=0,1,2
        mjx-musc -m experiment.seed=0,1,2 hydra.sweep.dir=runs/multirun/s1 run.resume=true
        mjx-musc -m hydra/launcher=slurm hydra.launcher.partition=gpu experiment.seed=0,1,2
        mjx-musc experiment=mae experiment.network.epochs=100
        mjx-musc experiment=demo experiment.n_scenarios=4 body=arm_box
      Use --hydra-help for Hydra's own options.
  # Multirun (-m): job <n> writes its run directory <sweep.dir>/<n> (run.dir, unless
  # given), next to Hydra's multirun.yaml; each job's overrides.yaml says which job it is
  # (mjx_musc.runs.sweep_jobs lists them). Other launchers: hydra/launcher=local
  # (submitit, local processes) or hydra/launcher=slurm (configs/hydra/launcher/).
  sweep:
    dir: ${run.root}/multirun/${now:%Y%m%d-%H%M%S}
    subdir: ${hydra.job.num}
