# A nonlinear example beyond the paper: a kinematic bicycle (wheelbase L = 0.5 m,
# states px, py in m and heading theta in rad; inputs speed v in m/s and steering
# angle steer in rad; speeds 0.5-1.5 m/s) written as expressions, with a
# tracking law that works in curvature: the applied steering angle is
# atan(L * kappa) with kappa = tan(steer)/L + ky * (lateral error) + ktheta *
# (heading error), and the applied speed corrects the along-track error. With
# ky = 1 the lateral error's effect on the heading cancels the heading's effect
# on the lateral motion, and the Euclidean matrix measure of the closed-loop
# Jacobian is 0 over most of the region below (random samples never find more),
# but not near its corners: at steer = 0.5 with the tracking errors at their
# bounds it reaches 0.1078. Interval branch and bound certifies 0.1117 over the
# region, and the tube grows to an erosion of 0.438 m. (`metric: search` finds a
# metric with cond 1.3 certified at 0.079, erosion 0.400, in about 10 times the
# time.) The straight line from start to goal runs through the cone; the wall
# below and the tree above leave one passage, between cone and tree.
# The tracking-error box is set by hand: `reference_error: auto` finds a smaller
# box (about +-0.4) with a lower region rate, but it leaves the plan so little
# room for its own tracking error that J_d more than doubles (docs/theory.md
# section 4.8); with this box the rate certified along the plan's tube does better.
name: kinematic_car
description: Kinematic bicycle with a curvature-domain tracking law, slalom between obstacles, delta = 1e-3
model:
  type: expression
  states: [px, py, theta]
  inputs: [v, steer]
  parameters: {L: 0.5}
  dynamics:
    px: "v * cos(theta)"
    py: "v * sin(theta)"
    theta: "v * tan(steer) / L"
feedback:
  type: expression
  parameters: {kx: 0.3, ky: 1.0, ktheta: 2.0}
  law:
    v: "v + kx * (cos(theta) * (ref_px - px) + sin(theta) * (ref_py - py))"
    steer: "atan(tan(steer) + L * (ky * (-sin(theta) * (ref_px - px) + cos(theta) * (ref_py - py)) + ktheta * (ref_theta - theta)))"
noise:
  g: 0.03
start: [0.0, 0.0, 0.0]
goal:
  state: [4.0, 0.0, 0.0]
  terminal: [equality, equality, free]
horizon:
  T: 5.0
  intervals: 250
inputs:
  lower: [0.5, -0.5]
  upper: [1.5, 0.5]
cost:
  guess: [1.0, 1.0, 0.0]
  input: 0.5
  reference: 1.0
obstacles:
  - {name: cone, shape: sphere, axes: [px, py], center: [2.0, 0.0], radius: 0.4}
  - {name: tree, shape: sphere, axes: [px, py], center: [2.0, 1.6], radius: 0.3}
  - {name: wall, shape: box, axes: [px, py], lower: [1.0, -2.0], upper: [3.0, -0.9]}
  - {name: post, shape: sphere, axes: [px, py], center: [3.3, 0.8], radius: 0.25}
workspace:
  axes: [px, py]
  lower: [-1.0, -2.0]
  upper: [5.0, 2.5]
tube:
  delta: 1.0e-3
  epsilon: 0.9
  window: 0.01
  rate:
    method: interval
    samples: 20000
    seed: 0
    region:
      state: {lower: [-1.0, -2.0, -3.141592653589793], upper: [5.0, 2.5, 3.141592653589793]}
      input: {lower: [0.5, -0.5], upper: [1.5, 0.5]}
      reference_error: {lower: [-0.5, -0.5, -0.5], upper: [0.5, 0.5, 0.5]}
