# The unicycle's heading given in degrees (90) instead of radians.
name: angle_in_degrees
model: {type: unicycle}
feedback: {type: unicycle_tracking, kx: 0.5, ky: 0.5, ktheta: 0.8}
noise: {g: 0.04}
start: [0.0, 0.0, 90]
goal: {state: [2.0, 2.0, 0.7853981633974483], terminal: [equality, equality, free]}
horizon: {T: 3.0, intervals: 150}
inputs: {lower: [0.0, -2.0], upper: [1.5, 2.0]}
obstacles:
  - {name: centre, shape: sphere, axes: [px, py], center: [1.05, 0.95], radius: 0.3}
workspace: {axes: [px, py], lower: [-1.0, -1.0], upper: [3.0, 3.0]}
tube:
  delta: 1.0e-3
  epsilon: 0.9
  window: 0.01
  rate:
    method: sampled
    samples: 20000
    region:
      state: {lower: [-1.0, -1.0, -3.141592653589793], upper: [3.0, 3.0, 3.141592653589793]}
      input: {lower: [0.0, -2.0], upper: [1.5, 2.0]}
      reference_error: {lower: [-0.6, -0.6, -0.6], upper: [0.6, 0.6, 0.6]}
