# The seed paper's setting: centre-of-mass phase, task space (no robot).
# Body angular velocity as 20 sinusoidal segments, control points in ±1 rad/s, 10 s.
name: paper_com
phase: com              # com | inertia | full
criterion: E            # E: max λ_min(G) | D: max log det G | A: min trace G⁻¹
duration: 10.0          # s
excitation:
  kind: segments
  segments: 20
  omega_max: 1.0        # rad/s, box bound on every control point
  rest_to_rest: false
object:                 # nominal object (the COM phase needs its mass)
  mass: 1.0             # kg
  com: [0.0, 0.0, 0.05] # m, sensor frame
  inertia: [0.002, 0.002, 0.002]  # kg·m² about the COM (diagonal)
noise:                  # a wrist F/T sensor on a moving arm (vibration included)
  force: 0.5            # N, per axis
  torque: 0.02          # N·m, per axis
quadrature:             # 5 Gauss points on each of the 20 segments: G within 2e-4 (relative)
  rule: gauss-legendre  # of the exact integral; 201 trapezoid nodes give 3e-4
  nodes: 100
  order: 5
multistart:
  starts: 8
  seed: 0
output_rate: 1000       # Hz
