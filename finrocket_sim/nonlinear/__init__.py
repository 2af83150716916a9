"""The nonlinear MuJoCo rig: engine plugins, the model builder, the simulator, finite-
difference linearization and the step-rate bench."""
