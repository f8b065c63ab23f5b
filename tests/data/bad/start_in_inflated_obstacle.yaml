name: double_integrator_3d
description: Paper Sec. IV-A, 3-D double integrator, delta = 1e-4
model:
  type: double_integrator
  axes: 3
  mass: 1.0
feedback:
  type: linear
  K:
  - - -10.0
    - 0.0
    - 0.0
    - -5.0
    - 0.0
    - 0.0
  - - 0.0
    - -10.0
    - 0.0
    - 0.0
    - -5.0
    - 0.0
  - - 0.0
    - 0.0
    - -10.0
    - 0.0
    - 0.0
    - -5.0
noise:
  g: 0.08
start:
- 0.55
- 0.2
- 0.6
- 0
- 0
- 0
goal:
  state:
  - 2.0
  - 2.0
  - 2.0
  - 0.0
  - 0.0
  - 0.0
  terminal: equality
horizon:
  T: 5.0
  intervals: 50
inputs:
  lower:
  - -10.0
  - -10.0
  - -10.0
  upper:
  - 10.0
  - 10.0
  - 10.0
cost:
  guess: 1.0
  input: 0.5
  reference: 1.0
obstacles:
- name: centre
  shape: sphere
  axes:
  - px
  - py
  - pz
  center:
  - 1.0
  - 1.05
  - 0.95
  radius: 0.35
- name: low
  shape: sphere
  axes:
  - px
  - py
  - pz
  center:
  - 0.55
  - 0.2
  - 0.9
  radius: 0.25
- name: high
  shape: sphere
  axes:
  - px
  - py
  - pz
  center:
  - 1.35
  - 1.9
  - 1.2
  radius: 0.25
- name: slab
  shape: box
  axes:
  - px
  - py
  - pz
  lower:
  - 1.6
  - 0.6
  - 1.2
  upper:
  - 2.4
  - 1.3
  - 1.7
workspace:
  axes:
  - px
  - py
  - pz
  lower:
  - -1.0
  - -1.0
  - -1.0
  upper:
  - 3.0
  - 3.0
  - 3.0
tube:
  # Theorem 1's radius is positive at t = 0 (the Gaussian tube's is nearly 0): the start is inside its inflation
  bound: theorem1
  delta: 0.0001
  epsilon: 0.9
  window: 0.01
  rate:
    method: lmi
    objective: erosion
