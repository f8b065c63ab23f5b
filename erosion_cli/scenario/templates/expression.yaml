# yaml-language-server: $schema=./erosion.schema.json
# A scenario for `erosion`, written by `erosion init --model expression`.
# Check it with `erosion check FILE`, solve it with `erosion solve FILE -o result.h5`.
# The modeline above lets editors with the YAML language server validate this file
# against the schema that `erosion schema -o erosion.schema.json` writes next to it.
# Expression models declare no units: the states' units are whatever the formulas
# mean (here m, m and rad; speed in m/s, steering angle in rad); times are in seconds.

name: my_kinematic_car                # free text, stored in the result file
description: A kinematic bicycle written as formulas, with a tracking law in curvature

model:
  type: expression                    # a model written as formulas (parsed, never evaluated by Python)
  states: [px, py, theta]             # names: obstacles, workspace and the result file use them
  inputs: [v, steer]
  parameters: {L: 0.5}                # named constants (here the wheelbase, m)
  dynamics:                           # one formula per state: its time derivative, in the states,
    px: "v * cos(theta)"              # the APPLIED inputs and the parameters (quote every formula)
    py: "v * sin(theta)"
    theta: "v * tan(steer) / L"

feedback:
  type: expression                    # or linear (w = u + K (x - x_ref), stabilising gains negative)
  parameters: {kx: 0.3, ky: 1.0, ktheta: 2.0}
  law:                                # one formula per input: the applied input, in the states, the
                                      # feed-forward inputs, the references ref_<state> and parameters
    v: "v + kx * (cos(theta) * (ref_px - px) + sin(theta) * (ref_py - py))"
    steer: "atan(tan(steer) + L * (ky * (-sin(theta) * (ref_px - px) + cos(theta) * (ref_py - py)) + ktheta * (ref_theta - theta)))"

noise:
  g: 0.03                             # dX = f dt + g dW with g I

start: [0.0, 0.0, 0.0]                # px, py, theta
goal:
  state: [3.0, 0.0, 0.0]
  terminal: [equality, equality, free]  # one mode per state: the final heading is free

horizon:
  T: 4.0                              # s
  intervals: 60                       # control intervals (u and x_ref are held on each)

inputs:                               # bounds on the feed-forward u: speed and steering angle
  lower: [0.5, -0.5]
  upper: [1.5, 0.5]

cost:
  guess: [1.0, 1.0, 0.0]              # per state: the heading is not pulled to the straight line's
  input: 0.5
  reference: 1.0

obstacles:                            # kept clear with probability 1 - delta over the whole horizon
  - {name: cone, shape: sphere, axes: [px, py], center: [1.5, 0.1], radius: 0.3}

workspace:                            # optional box the state must stay in
  axes: [px, py]
  lower: [-1.0, -2.0]
  upper: [4.0, 2.0]

tube:
  delta: 1.0e-3                       # the allowed probability of a collision over [0, T]
  epsilon: 0.9                        # free parameter of the tube bound in (0, 1), or auto
  window: 0.01                        # s, the bound's time window, or auto
  rate:
    # Nonlinear closed loop: the rate is certified over this region by interval branch and
    # bound; the optimiser keeps the tube inside it. method: sampled gives an ESTIMATE instead.
    # reference_error: auto picks the smallest tracking-error box that holds the tube of
    # the rate certified over it; a box {lower: [...], upper: [...]} sets it by hand.
    method: interval
    samples: 20000
    seed: 0
    region:
      state: {lower: [-1.0, -2.0, -3.141592653589793], upper: [4.0, 2.0, 3.141592653589793]}
      input: {lower: [0.5, -0.5], upper: [1.5, 0.5]}
      reference_error: auto
