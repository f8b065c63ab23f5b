# yaml-language-server: $schema=./erosion.schema.json
# A scenario for `erosion`, written by `erosion init --model linear`.
# Check it with `erosion check FILE`, solve it with `erosion solve FILE -o result.h5`.
# The modeline above lets editors with the YAML language server validate this file
# against the schema that `erosion schema -o erosion.schema.json` writes next to it.
# Units: seconds for times, the states' own units elsewhere (here m and m/s).

name: my_linear_system
description: A planar point mass with linear drag, written as dx/dt = A x + B w

model:
  type: linear                        # dx/dt = A x + B w, w the applied input
  states: [px, py, vx, vy]            # names used by obstacles, workspace and the result file
  inputs: [ax, ay]                    # m/s^2
  A: [[0, 0, 1, 0],
      [0, 0, 0, 1],
      [0, 0, -0.2, 0],                # 1/s: linear drag
      [0, 0, 0, -0.2]]
  B: [[0, 0], [0, 0], [1, 0], [0, 1]]

feedback:
  # The applied input is w = u + K (x - x_ref), K of shape inputs x states: with this
  # sign convention the STABILISING GAINS ARE NEGATIVE.
  type: linear
  K: [[-6.0, 0.0, -4.0, 0.0],
      [0.0, -6.0, 0.0, -4.0]]

noise:
  g: [0.01, 0.01, 0.05, 0.05]         # dX = f dt + g dW: one value per state (a diagonal g)

start: [0.0, 0.0, 0.0, 0.0]           # px, py (m), vx, vy (m/s)
goal:
  state: [3.0, 0.0, 0.0, 0.0]
  terminal: equality                  # equality, cost or free; one mode, or one per state

horizon:
  T: 5.0                              # s
  intervals: 50                       # control intervals (u and x_ref are held on each)

inputs:
  lower: [-8.0, -8.0]                 # bounds on the feed-forward u (null: unbounded)
  upper: [8.0, 8.0]

obstacles:                            # kept clear with probability 1 - delta over the whole horizon
  - {name: block, shape: box, axes: [px, py], lower: [1.2, -0.6], upper: [1.8, 0.2]}

workspace:
  axes: [px, py]
  lower: [-1.0, -1.5]
  upper: [4.0, 1.5]

tube:
  delta: 1.0e-3                       # the allowed probability of a collision over [0, T]
  epsilon: 0.9                        # in (0, 1), or auto
  window: 0.01                        # s, or auto
  rate: {method: lmi}                 # a linear closed loop: the rate is certified by an LMI
