"""The jobs the commands run: solve, validate, mpc, compare, the tube report, with their progress reporting."""
