"""Runs of the models: scenarios, the runner, the linear-validity envelope and the
regression gate."""
