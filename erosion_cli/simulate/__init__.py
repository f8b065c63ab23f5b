"""Monte-Carlo simulation of the stochastic closed loop, the statistics of what it finds, and the records of a validation and of receding-horizon runs."""
