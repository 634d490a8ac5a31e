hydra:
  run:
    dir: .
  sweep:
    dir: /work/main/docs/runs/regime_cpu
    subdir: ${hydra.job.num}
  launcher:
    _target_: hydra._internal.core_plugins.basic_launcher.BasicLauncher
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params: null
  help:
    app_name: mjx-musc
    header: "mjx-musc: experiments with a tendon-driven musculoskeletal arm in MuJoCo\
      \ MJX.\nexperiment=comparison (default): the paper's comparison of the nine\n\
      \  compensation methods over many simulated teachings (trains the MAE first);\n\
      experiment=mae: collect data, train the Musculoskeletal AutoEncoder, EST/CTRL;\n\
      experiment=wiping / experiment=drawing: the paper's task experiments (IK plan,\n\
      \  teaching by an impedance hand, every method, contact and trace metrics);\n\
      experiment=sweep: the comparison over a grid of parameters in one program;\n\
      experiment=demo: random postures held under random pushes.\nOutputs go to run.dir,\
      \ or to a fresh <run.root>/<experiment.name>/<timestamp>;\nHydra writes nothing\
      \ else.\n"
    footer: "Examples:\n  mjx-musc experiment.n_teachings=4096 experiment.batch_size=16384\n\
      \  mjx-musc experiment.mae.checkpoint=runs/mae/<timestamp>/checkpoint\n  mjx-musc\
      \ experiment.body_model=exact realism=off\n  mjx-musc -m experiment.seed=0,1,2\n\
      \  mjx-musc -m experiment.seed=0,1,2 hydra.sweep.dir=runs/multirun/s1 run.resume=true\n\
      \  mjx-musc -m hydra/launcher=slurm hydra.launcher.partition=gpu experiment.seed=0,1,2\n\
      \  mjx-musc experiment=mae experiment.network.epochs=100\n  mjx-musc experiment=demo\
      \ experiment.n_scenarios=4 body=arm_box\nUse --hydra-help for Hydra's own options.\n"
    template: '${hydra.help.header}

      == Configuration groups ==

      Compose your configuration from those groups (group=option)


      $APP_CONFIG_GROUPS


      == Config ==

      Override anything in the config (foo.bar=value)


      $CONFIG


      ${hydra.help.footer}

      '
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][HYDRA] %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    loggers:
      logging_example:
        level: DEBUG
    disable_existing_loggers: false
  job_logging:
    version: 1
    formatters:
      simple:
        format: '%(levelname)s %(name)s: %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stderr
    root:
      level: WARNING
      handlers:
      - console
    disable_existing_loggers: false
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks: {}
  output_subdir: null
  overrides:
    hydra:
    - hydra.sweep.dir=/work/main/docs/runs/regime_cpu
    - hydra.mode=MULTIRUN
    task:
    - experiment=regime
    - body_model=mae_pushes,mae_no_pushes,exact
    - run.resume=true
    - run.physics_check=warn
  job:
    name: mjx-musc
    chdir: false
    override_dirname: body_model=mae_pushes,mae_no_pushes,exact,experiment=regime,run.physics_check=warn,run.resume=true
    id: ???
    num: ???
    config_name: config
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys: []
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /tmp/regime_src
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: /tmp/regime_src/configs
      schema: file
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: ???
    choices:
      body_model: null
      experiment: regime
      experiment/mae_training@experiment.mae: default
      realism: default
      controller: default
      body: arm
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: quiet
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: basic
      hydra/output: default
  verbose: false
body:
  mjcf: arm
  muscles: null
  unit:
    grommet_k1: 15000.0
    grommet_k2: 20000000.0
    dyneema_k: 200000.0
    damping: 50.0
    motor_time_constant: 0.02
    motor_speed_limit: 0.2
    motor_tension_limit: 600.0
  unit_overrides: {}
  force_site: hand
  record_sites:
  - hand
  contact_geoms: []
  soft_joint_limits: true
  joint_limit_stiffness: 100.0
  joint_limit_damping: 2.0
  posture_range: null
controller:
  control_period: 0.008
  keyframe_period: 0.2
  stiffness: 50000.0
  f_bias: 10.0
  limiter:
    enabled: false
    f_max: 100.0
    c_minus_mm: 0.001
    c_plus_mm: 0.003
    c_gain_mm: 2.0
realism:
  enabled: true
  joint_friction: 0.05
  joint_friction_velocity: 0.05
  tendon_friction: 2.0
  tendon_friction_velocity: 0.005
  sensor_noise_std: 1.0
  sensor_bias: 0.0
  elastic_degradation: 0.0
experiment:
  mae:
    checkpoint: null
    data:
      n_scenarios: 384
      n_keyframes: 50
      batch_size: 128
      keyframes_per_target: 5
      move_keyframes: 2
      f_min_range:
      - 15.0
      - 60.0
      max_force: 50.0
      no_force_fraction: 0.25
      n_pushes: 3
      split:
      - 0.8
      - 0.1
      - 0.1
      analytic_samples: 20000
    network:
      hidden_sizes:
      - 256
      - 256
      - 256
      activation: swish
      residual: true
      learning_rate: 0.003
      final_learning_rate_fraction: 0.01
      warmup_steps: 200
      batch_size: 256
      epochs: 60
      weight_decay: 0.0
      grad_clip: 1.0
      masks:
      - - 1
        - 1
        - 0
      - - 0
        - 1
        - 1
      - - 1
        - 0
        - 1
      - - 1
        - 1
        - 1
      mask_probs:
      - 0.25
      - 0.25
      - 0.25
      - 0.25
      given_weight: 0.1
      online_learning_rate: 0.0003
      seed: 0
  kind: sweep
  name: regime
  seed: 0
  n_teachings: 64
  methods:
  - ALL
  - W-HS
  - W-ES
  - W-HE
  - W-H
  - W-E
  - W-S
  - NONE
  - THETA
  limiter:
  - false
  - true
  body_model: mae
  excluded_muscles: []
  batch_size: 4096
  time_chunk: null
  plot_teaching: 0
  motion:
    duration: 14.0
    waypoints:
    - - 0.15
      - 0.85
      - 0.75
      - 0.85
      - 0.3
    - - 0.15
      - 0.85
      - 0.75
      - 0.85
      - 0.3
    - - 0.5
      - 0.85
      - 0.9
      - 0.5
      - 0.3
    - - 0.3
      - 0.95
      - 0.6
      - 0.95
      - 0.3
    - - 0.65
      - 0.9
      - 0.95
      - 0.3
      - 0.3
    - - 0.15
      - 0.85
      - 0.75
      - 0.85
      - 0.3
    - - 0.15
      - 0.85
      - 0.75
      - 0.85
      - 0.3
    times:
    - 0.0
    - 1.0
    - 4.0
    - 7.0
    - 10.0
    - 13.0
    - 14.0
  teaching:
    max_force: 40.0
    n_pushes: 3
    push_duration:
    - 1.5
    - 4.0
    push_bandwidth: 1.0
    force_scale: 1.0
  ctrl:
    f_min: 20.0
    iterations: 400
    reg: 1.0e-08
  oracle:
    enabled: false
    n_teachings: 4
    steps: 30
    learning_rate_mm: 0.05
    batch_size: 64
  demonstrations:
    enabled: false
    n_corrections: 8
    counts:
    - 1
    - 2
    - 4
    - 8
    methods:
    - ALL
    - NONE
    - THETA
    limiter: false
    force_jitter: 0.15
    direction_jitter_deg: 10.0
    timing_jitter: 0.1
  axes:
    controller:
      stiffness:
      - 50000.0
      - 10000.0
    experiment:
      teaching:
        force_scale:
        - 0.0
        - 0.5
        - 1.0
        - 2.0
        - 4.0
  grid: true
  teachings:
  - 16
backend: auto
run:
  dir: null
  root: runs
  jax_cache_dir: ${oc.env:MJX_MUSC_JAX_CACHE,'~/.cache/mjx_musc/jax'}
  resume: true
  physics_check: warn
