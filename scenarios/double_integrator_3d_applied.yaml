# The paper's first case study (Sec. IV-A) with its own gain K = [-10 I, -5 I] and limits on the
# *applied* input u + K (X - x_ref) of +-10 per axis, to hold for all t with probability 1 - 1e-4
# on the same event as the obstacle constraints (docs/theory.md section 6.1). With the paper's K the
# feedback may use up to 63 % of each half-range on the tube's edge, so the feed-forward keeps
# within about +-3.7; compare scenarios/double_integrator_3d_synth.yaml, where K is designed.
name: double_integrator_3d_applied
description: Paper Sec. IV-A with the paper's K and applied-input limits +-10, delta = 1e-4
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
  applied:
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
