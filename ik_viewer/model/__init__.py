"""The model: the frozen skeleton and motion, Euler rotations, forward kinematics."""
