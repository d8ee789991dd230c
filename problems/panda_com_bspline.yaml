# panda_com with quintic B-splines instead of the Fourier series: each node depends on six
# control points per joint, so Ipopt's linear solves per iteration take about half as long,
# but it needs more iterations here; a whole solve is about as fast (see the README).
name: panda_com_bspline
phase: com
criterion: E
duration: 10.0          # s
robot:
  model: panda
  sensor_frame: panda_hand_tcp
  locked_joints: [panda_finger_joint1, panda_finger_joint2]
  home: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]   # rad
object:
  mass: 1.0
  com: [0.0, 0.0, 0.05]
  inertia: [0.002, 0.002, 0.002]
excitation:
  kind: bspline
  control_points: 8     # free interior points per joint (the ends hold q(0) = q(T))
  center: free          # free: q(0) = q(T) optimised | home: fixed at robot.home
  center_range: 0.5     # rad, random starts draw q(0) within home ± this
limits:
  margin: 0.05          # keep 5 % off every limit
  position: true
  velocity: true
  acceleration: true
  jerk: true
  torque: true
  table_height: 0.15    # m, sensor origin stays above this height
noise:                  # a wrist F/T sensor on a moving arm (vibration included)
  force: 0.5            # N, per axis
  torque: 0.02          # N·m, per axis
quadrature:
  rule: trapezoid
  nodes: 41
solver:
  max_iter: 300
  tol: 1.0e-6
  hessian: exact
multistart:
  starts: 8
  seed: 0
output_rate: 1000
