# The realism regime's body model (a): a robot that learned its own body, friction
# included — the MAE trained in the run on data collected at the job's realism, then the
# comparison at that same realism (a one-point sweep whose point is the job's realism).
# One Hydra job per friction point of experiment=realism_regime:
#   mjx-musc -m experiment=realism_regime_own_mae backend=c \
#     realism.tendon_friction=2,10,20,40,60 realism.joint_friction=0.05,0.5 \
#     hydra.sweep.dir=docs/runs/realism_regime_cpu/own_mae
# LEARNED is left out: its network was trained with the default MAE (body model (b)).
defaults:
  - realism_regime
  - _self_

name: realism_regime_own_mae
mae:
  checkpoint: null       # trained in the run at the job's realism
compensation:
  checkpoint: null
axes:
  realism:
    tendon_friction: ["${realism.tendon_friction}"]
    joint_friction: ["${realism.joint_friction}"]
    sensor_bias: ["${realism.sensor_bias}"]
    elastic_degradation: ["${realism.elastic_degradation}"]
