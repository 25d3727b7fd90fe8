"""Linear Inverted Pendulum footstep planner (capture-point step pattern generation)."""
