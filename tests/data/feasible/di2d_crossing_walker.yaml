# A 2-D double integrator whose straight line is crossed by a moving ball: the ball is where
# the straight-line guess is (2, 0) at t = 2.5 s, the time that guess crosses its path.
name: di2d_crossing_walker
model: {type: double_integrator, axes: 2}
feedback: {type: pd, kp: -10.0, kd: -5.0}
noise: {g: 0.06}
start: [0.0, 0.0, 0.0, 0.0]
goal: {state: [4.0, 0.0, 0.0, 0.0], terminal: equality}
horizon: {T: 5.0, intervals: 200}
inputs: {lower: [-10.0, -10.0], upper: [10.0, 10.0]}
obstacles:
  - {name: walker, shape: sphere, axes: [px, py], center: [2.0, -2.0], radius: 0.5,
     motion: {velocity: [0.0, 0.8]}}
workspace: {axes: [px, py], lower: [-1.0, -2.6], upper: [5.0, 2.6]}
tube: {delta: 1.0e-3, epsilon: 0.9, window: 0.01, rate: {method: lmi}}
