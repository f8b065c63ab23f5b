# The paper's second case study (Sec. IV-B): the kinematic unicycle with its
# tracking law (K_x = K_y = 0.5, K_theta = 0.8), noise g = 0.04 I3, from (0, 0)
# to (2, 2) in T = 3 s, avoiding the obstacles with probability 1 - 1e-3.
# The closed loop is nonlinear: its contraction rate is an upper bound of the
# Jacobian's Euclidean matrix measure certified by interval branch and bound.
# `reference_error: auto` sizes the tracking-error box: the smallest box whose
# certified rate gives a tube that fits inside it (docs/theory.md section 4.8).
# The rate is then certified again along the plan's tube, which the plan visits
# rather than the whole box, and the plan re-solved with it (section 4.7).
# The paper's hand-set box is `reference_error: {lower: [-0.6, -0.6, -0.6],
# upper: [0.6, 0.6, 0.6]}` (rate 0.3309 over it; the best point found is 0.3269,
# at speed 1.5 with tracking errors (-0.6, 0.6)). `method: sampled` gives an
# estimate instead; `metric: search` a constant metric chosen for the erosion.
name: unicycle
description: Paper Sec. IV-B, unicycle with tracking controller, delta = 1e-3
model:
  type: unicycle
feedback:
  type: unicycle_tracking
  kx: 0.5
  ky: 0.5
  ktheta: 0.8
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
