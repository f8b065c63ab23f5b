# The paper's unicycle with stiffer tracking gains (kx = ky = 0.8, ktheta = 1.2) and a disk on the line.
name: unicycle_stiff_gains
model: {type: unicycle}
feedback: {type: unicycle_tracking, kx: 0.8, ky: 0.8, ktheta: 1.2}
noise: {g: 0.02}
start: [0.0, 0.0, 0.7853981633974483]
goal: {state: [2.0, 2.0, 0.7853981633974483], terminal: [equality, equality, free]}
horizon: {T: 3.0, intervals: 200}
inputs: {lower: [0.0, -2.0], upper: [1.5, 2.0]}
obstacles:
  - {name: disk, shape: sphere, axes: [px, py], center: [1.0, 1.0], radius: 0.3}
workspace: {axes: [px, py], lower: [-1.0, -1.0], upper: [3.0, 3.0]}
tube:
  delta: 1.0e-3
  epsilon: 0.9
  window: 0.01
  rate:
    method: sampled
    samples: 50000
    region:
      state: {lower: [-1.0, -1.0, -3.141592653589793], upper: [3.0, 3.0, 3.141592653589793]}
      input: {lower: [0.0, -2.0], upper: [1.5, 2.0]}
      reference_error: auto
