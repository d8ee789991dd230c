"""What reads measured data: logs, ROS bags (bag.py), their kinematics, signals, sensor effects, estimation,
residual tests, the EKF and the diagnosis loop."""
