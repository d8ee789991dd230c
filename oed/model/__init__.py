"""The physics, symbolic and numeric: the wrench regressor, the robot and its CasADi kinematics,
the excitations, the Gramian, rotations and sampled trajectories."""
