"""The eroded optimal control problem: its typed form, the stage-wise NLP, clearance between nodes, pair screening, initial guesses, the solver and the premises re-checked on an accepted plan."""
