# scenarios/unicycle.yaml written with expressions: the same kinematic unicycle,
# the same tracking law (K_x = K_y = 0.5, K_theta = 0.8), noise, obstacles, tube
# and seed. The expressions perform the same floating-point operations as the
# built-in model, so both files give the same plan, rate and validation counts.
# In the law, `v` and `omega` are the feed-forward inputs and `ref_px`,
# `ref_py`, `ref_theta` the reference state; the law gives the applied input.
name: unicycle_expr
description: Paper Sec. IV-B written as an expression model, delta = 1e-3
model:
  type: expression
  states: [px, py, theta]
  inputs: [v, omega]
  dynamics:
    px: "v * cos(theta)"
    py: "v * sin(theta)"
    theta: "omega"
feedback:
  type: expression
  parameters: {kx: 0.5, ky: 0.5, ktheta: 0.8}
  law:
    v: "v + kx * (cos(theta) * (ref_px - px) + sin(theta) * (ref_py - py))"
    omega: "omega + ky * (-sin(theta) * (ref_px - px) + cos(theta) * (ref_py - py)) + ktheta * (ref_theta - theta)"
noise:
  g: 0.04
start: [0.0, 0.0, 0.7853981633974483]
goal:
  state: [2.0, 2.0, 0.7853981633974483]
  terminal: [equality, equality, free]
horizon:
  T: 3.0
  intervals: 300
inputs:
  lower: [0.0, -2.0]
  upper: [1.5, 2.0]
cost:
  guess: [1.0, 1.0, 0.0]
  input: 0.5
  reference: 1.0
obstacles:
  - {name: centre, shape: sphere, axes: [px, py], center: [1.05, 0.95], radius: 0.3}
  - {name: west, shape: sphere, axes: [px, py], center: [-0.2, 1.5], radius: 0.2}
  - {name: east, shape: sphere, axes: [px, py], center: [1.9, 0.6], radius: 0.2}
  - {name: gate, shape: box, axes: [px, py], lower: [0.6, 2.3], upper: [1.1, 2.8]}
workspace:
  axes: [px, py]
  lower: [-1.0, -1.0]
  upper: [3.0, 3.0]
tube:
  delta: 1.0e-3
  epsilon: 0.9
  window: 0.01
  rate:
    method: interval
    samples: 20000
    seed: 0
    region:
      state: {lower: [-1.0, -1.0, -3.141592653589793], upper: [3.0, 3.0, 3.141592653589793]}
      input: {lower: [0.0, -2.0], upper: [1.5, 2.0]}
      reference_error: auto
