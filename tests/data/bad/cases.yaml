# Expected exit code, message fragment(s) and, where not 1 to 3, the number of stderr lines of
# `erosion solve` for each bad scenario here.
A_not_finite.yaml:
  exit: 2
  fragment: model.A[0][1]
A_not_square.yaml:
  exit: 2
  fragment: 'model.A: expected a 2x2 matrix'
K_wrong_shape.yaml:
  exit: 2
  fragment: 'feedback.K: expected a 3x6 matrix'
binary.yaml:
  exit: 2
  fragment: binary file
box_bounds_reversed.yaml:
  exit: 2
  fragment: obstacles[3].lower[0]
delta_out_of_range.yaml:
  exit: 2
  fragment: 'tube.delta: Input should be less than 1'
delta_zero.yaml:
  exit: 2
  fragment: 'tube.delta: Input should be greater than 0'
duplicate_obstacle_names.yaml:
  exit: 2
  fragment: obstacle names must be unique
empty.yaml:
  exit: 2
  fragment: is empty
epsilon_out_of_range.yaml:
  exit: 2
  fragment: tube.epsilon
goal_in_inflated_obstacle.yaml:
  exit: 2
  fragment: 'goal_in_inflated_obstacle.yaml:39:3: goal.state: lies inside the inflated obstacle ''high'''
horizon_negative.yaml:
  exit: 2
  fragment: 'horizon.T: Input should be greater than 0'
inf.yaml:
  exit: 2
  fragment: start[0]
input_bounds_reversed.yaml:
  exit: 2
  fragment: 'inputs.lower[1]: lower bound 20.0 exceeds upper bound 10.0'
intervals_zero.yaml:
  exit: 2
  fragment: horizon.intervals
invalid_yaml.yaml:
  exit: 2
  fragment: invalid YAML
list.yaml:
  exit: 2
  fragment: the document is a list
interval_region_inverted.yaml:
  exit: 2
  fragment: 'tube.rate.region.reference_error.lower[1]: lower 0.7 must be below upper 0.6'
interval_without_reference_error.yaml:
  exit: 2
  fragment: 'tube.rate.region.reference_error: required: the feedback law reads the reference'
interval_region_wrong_size.yaml:
  exit: 2
  fragment: 'tube.rate.region.state.lower: expected 3 values, found 2'
lmi_on_unicycle.yaml:
  exit: 2
  fragment: 'tube.rate.method: lmi needs a linear closed loop'
missing_key.yaml:
  exit: 2
  fragment: 'tube: required field is missing'
nan.yaml:
  exit: 2
  fragment: obstacles[0].radius
noise_diagonal_wrong_length.yaml:
  exit: 2
  fragment: 'noise.g: expected a diagonal of length n = 6'
noise_wrong_shape.yaml:
  exit: 2
  fragment: 'noise.g: expected a matrix with n = 6 rows'
obstacle_center_wrong_length.yaml:
  exit: 2
  fragment: 'obstacles[0].center: expected 3 values'
obstacle_unknown_axis.yaml:
  exit: 2
  fragment: 'obstacles[2].axes: unknown coordinate(s) [''theta'']'
scalar.yaml:
  exit: 2
  fragment: the document is an integer
start_in_inflated_obstacle.yaml:
  exit: 2
  fragment: 'start_in_inflated_obstacle.yaml:31:1: start: lies inside the inflated obstacle ''low'''
start_in_obstacle.yaml:
  exit: 2
  fragment: 'start_in_obstacle.yaml:31:1: start: lies inside obstacle ''centre'''
start_wrong_length.yaml:
  exit: 2
  fragment: 'start: expected 6 values'
unknown_key.yaml:
  exit: 2
  fragment: did you mean 'horizon'
unknown_model_type.yaml:
  exit: 2
  fragment: "unknown_model_type.yaml:4:9: model.type: unknown type 'quadrotor'; expected one of 'double_integrator', 'unicycle', 'linear', 'expression'"
unknown_nested_key.yaml:
  exit: 2
  fragment: tube.delt
window_too_long.yaml:
  exit: 2
  fragment: 'tube.window: the window 10.0 s must be shorter than horizon.T'
wrong_type.yaml:
  exit: 2
  fragment: horizon.T
radius_overflow.yaml:
  exit: 2
  fragment: 'radius_overflow.yaml:125:3: tube: the tube radius is not finite'
reference_error_missing.yaml:
  exit: 2
  fragment: 'reference_error_missing.yaml:45:7: tube.rate.region.reference_error: required: the feedback law reads the reference'
several_errors.yaml:
  exit: 2
  lines: 6
  fragment:
    - "several_errors.yaml:19:13: goal.terminal: Input should be 'equality', 'cost' or 'free'; found 'equalty' (did you mean 'equality'?)"
    - 'several_errors.yaml:21:6: horizon.T: Input should be greater than 0'
    - "several_errors.yaml:22:3: horizon.intervalls: unknown key 'intervalls' (did you mean 'intervals'?)"
    - 'several_errors.yaml:32:86: obstacles[1].radius: Input should be a finite number'
    - 'several_errors.yaml:33:87: obstacles[2].radius: Input should be a finite number'
    - 'several_errors.yaml:40:10: tube.delta: Input should be less than 1'
several_dimension_problems.yaml:
  exit: 2
  lines: 3
  fragment:
    - 'several_dimension_problems.yaml:16:8: start: expected 6 values'
    - 'several_dimension_problems.yaml:18:10: goal.state: expected 6 values'
    - 'several_dimension_problems.yaml:31:63: obstacles[0].center: expected 3 values'
misspelt_model_type.yaml:
  exit: 2
  fragment: "misspelt_model_type.yaml:5:9: model.type: unknown type 'double_integrater' (did you mean 'double_integrator'?)"
misspelt_feedback_type.yaml:
  exit: 2
  fragment: "misspelt_feedback_type.yaml:7:9: feedback.type: unknown type 'unicycle_trackin' (did you mean 'unicycle_tracking'?)"
misspelt_obstacle_shape.yaml:
  exit: 2
  fragment: "misspelt_obstacle_shape.yaml:32:24: obstacles[1].shape: unknown shape 'spere' (did you mean 'sphere'?)"
misspelt_rate_method.yaml:
  exit: 2
  fragment: "misspelt_rate_method.yaml:44:13: tube.rate.method: unknown method 'lmii' (did you mean 'lmi'?)"
start_and_goal_in_obstacles.yaml:
  exit: 2
  lines: 2
  fragment:
    - "start_and_goal_in_obstacles.yaml:16:8: start: lies inside obstacle 'centre' by 0.35"
    - "start_and_goal_in_obstacles.yaml:18:10: goal.state: lies inside obstacle 'slab' by 0.2"
too_many_errors.yaml:
  exit: 2
  lines: 21
  fragment:
    - 'too_many_errors.yaml:31:84: obstacles[0].radius: Input should be greater than 0'
    - 'too_many_errors.yaml:50:86: obstacles[19].radius: Input should be greater than 0'
    - 'too_many_errors.yaml: ... and 5 more problems'
synthesize_without_applied.yaml:
  exit: 2
  fragment: synthesize needs finite inputs.applied.lower bounds
synthesize_applied_unbounded.yaml:
  exit: 2
  fragment: 'inputs.applied.upper: synthesize needs finite inputs.applied.upper'
synthesize_declared_rate.yaml:
  exit: 2
  fragment: 'tube.rate: synthesize designs the metric with the gain'
synthesize_uncontrollable.yaml:
  exit: 2
  fragment: 'feedback.input_share: no gain meets the input share 0.5 at any rate tried'
mis_signed_feedback.yaml:
  exit: 2
  # under tube.bound auto the exact Gaussian tube is the smaller at T for this unstable loop, and its radius
  # at t = 0 (the increment term times e^{c h}, docs/theory.md §13.1) already exceeds the start's distance 1
  # to the workspace, so the start is among the checks the depth fails.
  lines: 1
  fragment:
    - "mis_signed_feedback.yaml:4:11: feedback: the closed loop is unstable: the spectral abscissa of A + B K is +4 1/s"
    - "with the law w = u + K (x - x_ref) stabilising gains are negative"
    - "fails the checks of goal.state, start, workspace"
three_mistakes.yaml:
  exit: 2
  lines: 3
  fragment:
    - "three_mistakes.yaml:4:43: model.mas: unknown key 'mas' (did you mean 'mass'?)"
    - "three_mistakes.yaml:7:8: start: expected 4 values (px, py, vx, vy), found 3"
    - "three_mistakes.yaml:11:15: tube.delta: Input should be less than 1"
angle_in_degrees.yaml:
  exit: 2
  lines: 1
  fragment: "angle_in_degrees.yaml:6:19: start[2]: theta = 90 is beyond ±2π = ±6.283: angles are in radians (degrees? 90° is 1.5708 rad)"
goal_outside_region.yaml:
  exit: 2
  lines: 1
  fragment: "goal_outside_region.yaml:7:16: goal.state[0]: goal's px = 2 lies outside tube.rate.region.state, [-1, 1.8] for px"
goal_near_region_face.yaml:
  exit: 2
  lines: 1
  fragment:
    - "goal_near_region_face.yaml:7:16: goal.state[0]: goal's px = 2 is too near a face of tube.rate.region.state [-1, 2.3]"
    - "so px must lie in [-0.3899, 1.69] at T"
reference_error_too_small.yaml:
  exit: 2
  lines: 1
  fragment:
    - "reference_error_too_small.yaml:24:24: tube.rate.region.reference_error: the rate's region is too small for the tube"
    - "px in [-0.4, 0.4] is 0.8 wide and needs 2 x (0.5568 tube + 0.00041 bow between nodes) = 1.114, 0.314 more"
motion_velocity_wrong_length.yaml:
  exit: 2
  fragment: 'obstacles[0].motion.velocity: expected 2 values (one per axis), found 3'
motion_path_times_decrease.yaml:
  exit: 2
  fragment: 'obstacles[0].motion.path[2].t: times must increase: 2 s does not come after 3 s'
motion_velocity_and_path.yaml:
  exit: 2
  fragment: "obstacles[0].motion: expected exactly one of 'velocity'"
goal_in_moving_obstacle.yaml:
  exit: 2
  fragment: "goal.state: lies inside obstacle 'walker'"
