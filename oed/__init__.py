"""oed: optimal excitation design for the inertial parameters of a grasped object."""

__version__ = "0.1.0"
