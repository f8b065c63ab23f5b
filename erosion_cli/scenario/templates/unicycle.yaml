# yaml-language-server: $schema=./erosion.schema.json
# A scenario for `erosion`, written by `erosion init --model unicycle`.
# Check it with `erosion check FILE`, solve it with `erosion solve FILE -o result.h5`.
# The modeline above lets editors with the YAML language server validate this file
# against the schema that `erosion schema -o erosion.schema.json` writes next to it.
# Units: seconds for times, m for positions, rad for the heading, m/s and rad/s for inputs.

name: my_unicycle                     # free text, stored in the result file
description: The paper's unicycle and tracking law, one obstacle on the way

model:
  type: unicycle                      # states px, py (m), theta (rad); inputs v (m/s), omega (rad/s)

feedback:
  type: unicycle_tracking             # the paper's tracking law, gains positive here
  kx: 0.5
  ky: 0.5
  ktheta: 0.8

noise:
  g: 0.04                             # dX = f dt + g dW with g I

start: [0.0, 0.0, 0.0]                # px, py, theta
goal:
  state: [2.0, 0.0, 0.0]
  terminal: [equality, equality, free]  # one mode per state: the final heading is free

horizon:
  T: 2.5                              # s
  intervals: 60                       # control intervals (u and x_ref are held on each)

inputs:
  lower: [0.0, -2.0]                  # v, omega bounds on the feed-forward input
  upper: [1.5, 2.0]

cost:
  guess: [1.0, 1.0, 0.0]              # per state: do not pull the heading to the straight line's
  input: 0.5
  reference: 1.0

obstacles:                            # kept clear with probability 1 - delta over the whole horizon
  - {name: rock, shape: sphere, axes: [px, py], center: [1.0, 0.1], radius: 0.25}

workspace:                            # optional box the state must stay in
  axes: [px, py]
  lower: [-1.0, -2.0]
  upper: [3.0, 2.0]

tube:
  delta: 1.0e-3                       # the allowed probability of a collision over [0, T]
  epsilon: 0.9                        # free parameter of the tube bound in (0, 1), or auto
  window: 0.01                        # s, the bound's time window, or auto
  rate:
    # The closed loop is nonlinear: its rate is certified over this region of states,
    # feed-forward inputs and tracking errors (interval branch and bound); the optimiser
    # keeps the whole tube inside it. method: sampled gives an ESTIMATE instead.
    # reference_error: auto picks the smallest tracking-error box that holds the tube of
    # the rate certified over it; a box {lower: [...], upper: [...]} sets it by hand.
    method: interval
    samples: 20000
    seed: 0
    region:
      state: {lower: [-1.0, -2.0, -3.141592653589793], upper: [3.0, 2.0, 3.141592653589793]}
      input: {lower: [0.0, -2.0], upper: [1.5, 2.0]}
      reference_error: auto
