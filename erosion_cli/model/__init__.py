"""The closed-loop models: safe expressions of user dynamics, the vector fields with CasADi and numpy back ends, RK4 integration and the plan's cost."""
