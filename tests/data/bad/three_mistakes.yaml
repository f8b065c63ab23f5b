# Three mistakes in one file, reported in one run: a key typo in the model, a probability out of
# range and a start of the wrong length (checked against the model's states despite the typo).
name: three_mistakes
model: {type: double_integrator, axes: 2, mas: 1.0}
feedback: {type: pd, kp: -10.0, kd: -5.0}
noise: {g: 0.05}
start: [0.0, 0.0, 0.0]
goal: {state: [3.0, 1.0, 0.0, 0.0], terminal: equality}
horizon: {T: 4.0, intervals: 100}
workspace: {axes: [px, py], lower: [-1.0, -2.0], upper: [4.0, 3.0]}
tube: {delta: 1.5, epsilon: 0.9, window: 0.01, rate: {method: lmi}}
