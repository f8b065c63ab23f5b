# yaml-language-server: $schema=./erosion.schema.json
# A scenario for `erosion`, written by `erosion init --model double_integrator`.
# Check it with `erosion check FILE`, solve it with `erosion solve FILE -o result.h5`.
# The modeline above lets editors with the YAML language server validate this file
# against the schema that `erosion schema -o erosion.schema.json` writes next to it.
# Units: seconds for times, the states' own units elsewhere (here m and m/s).

name: my_double_integrator            # free text, stored in the result file
description: A point mass in the plane around one obstacle

model:
  type: double_integrator             # states px, py (m), vx, vy (m/s); inputs ux, uy (N)
  axes: 2                             # 2 gives px, py, vx, vy; 3 adds pz, vz and uz
  mass: 1.0                           # kg: dv/dt = u / mass

feedback:
  # The applied input is w = u + K (x - x_ref): with this sign convention the
  # STABILISING GAINS ARE NEGATIVE. pd means K = [kp I, kd I] (the paper's kp = -10, kd = -5).
  type: pd
  kp: -10.0                           # 1/s^2 per unit mass: position error to input
  kd: -5.0                            # 1/s per unit mass: velocity error to input

noise:
  g: 0.05                             # dX = f dt + g dW: scalar (g I), one value per state, or an n x m matrix

start: [0.0, 0.0, 0.0, 0.0]           # initial state, one value per state (px, py, vx, vy)
goal:
  state: [2.0, 0.0, 0.0, 0.0]         # target state
  terminal: equality                  # equality, cost or free; one mode, or one per state

horizon:
  T: 4.0                              # s
  intervals: 50                       # control intervals (u and x_ref are held on each)

inputs:                               # bounds on the feed-forward u (null: unbounded)
  lower: [-10.0, -10.0]
  upper: [10.0, 10.0]

cost:                                 # weights of guess |x - x_guess(t)|^2 + input |u|^2 + reference |x - x_ref|^2
  guess: 1.0                          # x_guess is the straight line from start to goal
  input: 0.5
  reference: 1.0
  terminal: 10.0                      # on the components whose terminal mode is cost

obstacles:                            # kept clear with probability 1 - delta over the whole horizon
  - name: rock
    shape: sphere                     # sphere, box (lower, upper) or polytope (G z <= h, or vertices)
    axes: [px, py]                    # the state coordinates z the obstacle lives in
    center: [1.0, 0.1]                # m
    radius: 0.3                       # m

workspace:                            # optional box the state must stay in
  axes: [px, py]
  lower: [-1.0, -1.5]
  upper: [3.0, 1.5]

tube:
  delta: 1.0e-3                       # the allowed probability of a collision over [0, T]
  epsilon: 0.9                        # free parameter of the tube bound in (0, 1), or auto
  window: 0.01                        # s, the bound's time window Delta t, or auto
  rate:
    method: lmi                       # the closed loop is linear: the rate is certified by an LMI
    objective: erosion                # choose the metric that erodes the obstacles least
