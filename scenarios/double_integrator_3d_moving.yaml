# The paper's first case study (Sec. IV-A): a 3-D double integrator with the
# feedback K = [-10 I, -5 I], noise g = 0.08 I6, from rest at the origin to rest
# at (2, 2, 2) in T = 5 s, avoiding the obstacles with probability 1 - 1e-4.
# The paper does not give its obstacle layout; this one blocks the straight line.
# Two obstacles move across the path the plan of the fixed scene takes: a ball at
# constant velocity that is where that plan is at t = 1 s, and a box that waits,
# then comes down through where that plan is at t = 3.5 s (a piecewise-linear path).
name: double_integrator_3d_moving
description: Paper Sec. IV-A, 3-D double integrator, delta = 1e-4, with two moving obstacles
model:
  type: double_integrator
  axes: 3
  mass: 1.0
feedback:
  type: linear
  K:
    - [-10.0, 0.0, 0.0, -5.0, 0.0, 0.0]
    - [0.0, -10.0, 0.0, 0.0, -5.0, 0.0]
    - [0.0, 0.0, -10.0, 0.0, 0.0, -5.0]
noise:
  g: 0.08
start: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
goal:
  state: [2.0, 2.0, 2.0, 0.0, 0.0, 0.0]
  terminal: equality
horizon:
  T: 5.0
  intervals: 500
inputs:
  lower: [-10.0, -10.0, -10.0]
  upper: [10.0, 10.0, 10.0]
cost:
  guess: 1.0
  input: 0.5
  reference: 1.0
obstacles:
  - {name: centre, shape: sphere, axes: [px, py, pz], center: [1.0, 1.05, 0.95], radius: 0.35}
  - {name: low, shape: sphere, axes: [px, py, pz], center: [0.55, 0.2, 0.9], radius: 0.25}
  - {name: high, shape: sphere, axes: [px, py, pz], center: [1.35, 1.9, 1.2], radius: 0.25}
  - {name: slab, shape: box, axes: [px, py, pz], lower: [1.6, 0.6, 1.2], upper: [2.4, 1.3, 1.7]}
  - name: walker
    shape: sphere
    axes: [px, py, pz]
    center: [-0.28, 0.52, 0.43]
    radius: 0.2
    motion: {velocity: [0.4, 0.0, 0.0]}
  - name: cart
    shape: box
    axes: [px, py, pz]
    lower: [0.94, 1.35, 2.52]
    upper: [1.24, 1.65, 2.82]
    motion:
      path:
        - {t: 0.0, offset: [0.0, 0.0, 0.0]}
        - {t: 2.0, offset: [0.0, 0.0, 0.0]}
        - {t: 3.5, offset: [0.0, 0.0, -0.9]}
        - {t: 5.0, offset: [0.0, 0.0, -1.2]}
workspace:
  axes: [px, py, pz]
  lower: [-1.0, -1.0, -1.0]
  upper: [3.0, 3.0, 3.0]
tube:
  delta: 1.0e-4
  epsilon: 0.9
  window: 0.01
  rate:
    method: lmi
    objective: erosion
