# A planar point mass with quadratic drag, written as expressions, under a linear feedback law:
# the closed loop is nonlinear, its rate sampled over a region of speeds and tracking errors. The
# gains make the symmetric part of the Jacobian negative semi-definite without drag, so the sampled
# Euclidean rate is about zero.
name: expression_drag
model:
  type: expression
  states: [px, py, vx, vy]
  inputs: [ax, ay]
  parameters: {c: 0.3}
  dynamics:
    px: "vx"
    py: "vy"
    vx: "ax - c * vx * sqrt(vx^2 + vy^2 + 0.01)"
    vy: "ay - c * vy * sqrt(vx^2 + vy^2 + 0.01)"
feedback:
  type: linear
  K: [[-1.0, 0.0, -2.0, 0.0], [0.0, -1.0, 0.0, -2.0]]
noise:
  g: [0.01, 0.01, 0.04, 0.04]
start: [0.0, 0.0, 0.0, 0.0]
goal: {state: [3.0, 0.0, 0.0, 0.0], terminal: equality}
horizon: {T: 4.0, intervals: 160}
inputs: {lower: [-5.0, -5.0], upper: [5.0, 5.0]}
obstacles:
  - {name: post, shape: sphere, axes: [px, py], center: [1.5, 0.0], radius: 0.3}
workspace: {axes: [px, py], lower: [-1.0, -2.0], upper: [4.0, 2.0]}
tube:
  delta: 1.0e-3
  epsilon: 0.9
  window: 0.01
  rate:
    method: sampled
    samples: 50000
    region:
      state: {lower: [-1.0, -2.0, -2.5, -2.5], upper: [4.0, 2.0, 2.5, 2.5]}
      input: {lower: [-5.0, -5.0], upper: [5.0, 5.0]}
      reference_error: auto
