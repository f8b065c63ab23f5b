name: lin
model:
  type: linear
  A:
  - - 0.0
    - .nan
  - - 0.0
    - 0.0
  B:
  - - 0.0
  - - 1.0
feedback:
  type: none
noise:
  g: 0.1
start:
- 0.0
- 0.0
goal:
  state:
  - 1.0
  - 0.0
horizon:
  T: 1.0
  intervals: 10
tube:
  delta: 0.001
  epsilon: 0.9
  rate:
    method: lmi
