name: moving_bad
model: {type: double_integrator, axes: 2}
feedback: {type: pd, kp: -10.0, kd: -5.0}
noise: {g: 0.06}
start: [0.0, 0.0, 0.0, 0.0]
goal: {state: [4.0, 0.0, 0.0, 0.0], terminal: equality}
horizon: {T: 5.0, intervals: 50}
workspace: {axes: [px, py], lower: [-1.0, -2.5], upper: [5.0, 2.5]}
tube: {delta: 1.0e-3, epsilon: 0.9, window: 0.01, rate: {method: lmi}}
obstacles:
  - {name: walker, shape: sphere, axes: [px, py], center: [4.0, -2.0], radius: 0.4, motion: {velocity: [0.0, 0.4]}}
