"""What reads measured data: logs, their kinematics, signals, sensor effects, estimation,
residual tests, the EKF and the diagnosis loop."""
