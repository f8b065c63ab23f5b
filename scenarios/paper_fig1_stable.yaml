# The paper's Fig. 1, right: dX = c X dt + sigma dW with c = -0.5, sigma = sqrt(0.1),
# T = 5, delta = 1e-3, epsilon = 15/16. `erosion tube` on this file with
# `--paths 5000 --plot FILE` draws the paths' |X_t - x_t| under r(t).
name: paper_fig1_stable
description: Paper Fig. 1 (right), scalar linear system, c = -0.5
model:
  type: linear
  A: [[-0.5]]
  B: [[1.0]]
  states: [x]
  inputs: [u]
feedback: {type: none}
noise:
  g: 0.31622776601683794
start: [0.0]
goal:
  state: [0.0]
  terminal: free
horizon:
  T: 5.0
  intervals: 500
cost: {guess: 0.0, input: 1.0, reference: 0.0, terminal: 0.0}
tube:
  delta: 1.0e-3
  epsilon: 0.9375
  window: 0.01
  rate: {method: lmi}
