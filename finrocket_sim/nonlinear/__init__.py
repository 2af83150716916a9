"""The nonlinear MuJoCo rig: engine plugins, the model builder, the rig (1 or N), finite-
difference linearization and the step-rate bench."""
