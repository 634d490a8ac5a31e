# Box wiping (paper §IV-C): an IK motion wipes the box's top and its near vertical face;
# body-model error (and the box's pose, which varies) lets the hand leave the vertical face;
# the teacher's impedance hand presses it onto the face; every method replays the taught
# motion without the teacher (limiter off). Schema mjx_musc.runners.tasks.TaskExperimentConfig.
#   mjx-musc experiment=wiping                                        # CPU default
#   mjx-musc experiment=wiping experiment.mae.checkpoint=runs/comparison/<stamp>/checkpoint
#   mjx-musc experiment=wiping experiment.n_variations=1024 experiment.batch_size=16384  # GPU
defaults:
  - mae_training@mae: default
  - override /body@_global_.body: arm_box
  - _self_

kind: wiping
name: wiping
seed: 0
n_variations: 8        # random variations (box pose, guidance stiffness and depth, noise)
methods: [ALL, W-HS, W-ES, W-HE, W-H, W-E, W-S, NONE, THETA]
masked_methods: []     # methods also run with masked_muscles left out (rows <method>-mask)
masked_muscles: []
excluded_muscles: []   # left out of every method's compensation
limiter: false         # the paper's wiping teaching: limiter off
f_max: null            # N; null: controller.limiter.f_max
body_model: mae        # mae (trained on the arm with contacts disabled, or loaded) | exact
batch_size: 4096       # rollouts per compiled call
object: box            # the scene's mocap body; its pose varies per variation
window: [6.2, 10.0]    # s: the vertical face's stroke (the evaluated part)
contact_threshold: 0.5 # N: normal force counted as contact
plot_variation: 0
path:                  # the hand's centre in the box's frame (box half-sizes 0.12, 0.2, 0.15 m;
  duration: 12.0       # hand radius 0.035 m; 4 mm pressed into top and face)
  waypoints:
    - [0.02, -0.02, 0.25]     # above the top
    - [0.02, -0.02, 0.181]    # on the top
    - [-0.10, -0.02, 0.181]   # wipe the top toward the near edge
    - [-0.16, -0.02, 0.22]    # over the edge
    - [-0.151, -0.02, 0.12]   # onto the near vertical face
    - [-0.151, -0.02, -0.02]  # wipe down the face
    - [-0.20, -0.02, -0.02]   # away
    - [-0.20, -0.02, -0.02]
  times: [0.0, 1.5, 4.0, 5.0, 6.0, 10.0, 11.0, 12.0]
ik:
  sites: [hand]
  offsets: [[0.0, 0.0, 0.0]]
  weights: [1.0]
  tolerance: [0.002]   # m
  rest: null           # fractions of the posture range; null: its middle
  damping: 0.02
  rest_gain: 0.05
  iterations: 60
guide:                 # the teacher presses the hand onto the vertical face
  shape: press
  hold: [5.6, 10.4]    # s
  normal: [1.0, 0.0, 0.0]    # into the near face (box frame)
  depth: [0.02, 0.04]  # m beyond the face, uniform per variation
  stiffness: [600.0, 1200.0] # N/m, uniform per variation
  damping: 10.0        # N*s/m
  max_force: 50.0      # N
  center: [0.0, 0.0, 0.0]    # (circle only)
  radius: 0.04
  axes: [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
  start_angle_deg: -135.0
variation:
  position: [0.015, 0.01, 0.01]  # m, half-widths of the box's uniform offset
  position_center: [0.0, 0.0, 0.0]  # m, its mean (world axes; +x: the box farther)
  yaw_deg: 2.0                   # deg, half-width about the vertical
video:
  enabled: true        # skipped with a message where no OpenGL backend is available
  methods: [ALL]
  variation: 0
  width: 480
  height: 360
  camera: null         # null: a free camera (azimuth/elevation deg, distance m)
  azimuth: 60.0
  elevation: -20.0
  distance: null       # m; null: framed from the body's bounding box and the object's centre
  fps: 24
  png_frames: false   # also every frame as PNG (always where no MP4 writer is installed)
ctrl:
  f_min: 20.0
  iterations: 400
  reg: 1.0e-08
mae:
  checkpoint: null     # e.g. the main job's runs/comparison/<stamp>/checkpoint
