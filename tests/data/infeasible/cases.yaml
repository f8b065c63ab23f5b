# Each infeasible scenario: `erosion solve` exits 3 and names this cause on stderr.
wall_no_passage.yaml: "'w1', 'w2', 'w3', 'w4' and 'w5' and the box's lower py and upper py faces separate the start from the goal"
start_walled_in.yaml: "'north', 'south', 'east' and 'west' separate the start from the goal"
input_bounds_too_tight.yaml: "the bounds are too tight for the horizon"
terminal_unreachable.yaml: "the terminal equality cannot be met"
applied_limits_too_tight.yaml: "the applied-input limits are narrower than the tube"
