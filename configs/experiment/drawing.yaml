# Drawing (paper §IV-D): a pen on the hand, a whiteboard; an IK square; the teacher guides
# the pen along a circle (limiter on at 200 N); every method replays the taught motion,
# ALL also with two elbow muscles left out of the compensation (the paper's fix, §V).
# Schema mjx_musc.runners.tasks.TaskExperimentConfig.
#   mjx-musc experiment=drawing                                       # CPU default
#   mjx-musc experiment=drawing experiment.n_variations=1024 experiment.batch_size=16384
defaults:
  - mae_training@mae: default
  - override /body@_global_.body: arm_whiteboard
  - _self_

kind: drawing
name: drawing
seed: 0
n_variations: 8        # random variations (board pose, guidance stiffness and depth, noise)
methods: [ALL, W-HS, W-ES, W-HE, W-H, W-E, W-S, NONE, THETA]
masked_methods: [ALL]  # also reproduced with masked_muscles left out (row ALL-mask)
masked_muscles: [brachialis, triceps_lat]  # the two monoarticular elbow muscles
excluded_muscles: []
limiter: true          # the paper's drawing teaching: limiter on ...
f_max: 200.0           # ... at 200 N
body_model: mae
batch_size: 4096
object: whiteboard
window: [1.6, 11.4]    # s: the drawing (pen on the board)
contact_threshold: 0.5 # N
plot_variation: 0
path:                  # the pen tip in the board's frame (front face at x = -0.01 m;
  duration: 13.0       # 3 mm pressed in); a square of 8 cm
  waypoints:
    - [-0.05, -0.04, -0.04]   # off the board
    - [-0.007, -0.04, -0.04]  # touch the first corner
    - [-0.007, 0.04, -0.04]
    - [-0.007, 0.04, 0.04]
    - [-0.007, -0.04, 0.04]
    - [-0.007, -0.04, -0.04]
    - [-0.05, -0.04, -0.04]   # lift off
    - [-0.05, -0.04, -0.04]
  times: [0.0, 1.5, 4.0, 6.5, 9.0, 11.5, 12.5, 13.0]
ik:
  sites: [pen_tip, hand]     # the hand behind the tip: the pen roughly normal to the board
  offsets: [[0.0, 0.0, 0.0], [-0.126, 0.0, 0.0]]
  weights: [1.0, 0.2]
  tolerance: [0.003, 0.08]   # m: the tip precisely, the pen's tilt loosely
  rest: null
  damping: 0.02
  rest_gain: 0.05
  iterations: 60
guide:                 # the teacher guides the pen along a circle inscribed in the square
  shape: circle
  hold: [1.5, 11.5]    # s; one turn in this window
  normal: [1.0, 0.0, 0.0]    # into the board (board frame)
  depth: [0.005, 0.015]      # m beyond the surface, uniform per variation
  stiffness: [2000.0, 4000.0]  # N/m, uniform per variation
  damping: 30.0
  max_force: 80.0
  center: [-0.01, 0.0, 0.0]  # on the surface, board frame
  radius: 0.04
  axes: [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
  start_angle_deg: -135.0    # the square's first corner's direction
variation:
  position: [0.01, 0.01, 0.01]
  position_center: [0.0, 0.0, 0.0]  # m, mean offset of the board from its planned pose
  yaw_deg: 2.0
video:
  enabled: true
  methods: [ALL, ALL-mask]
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
  checkpoint: null
