"""The kinematics layer: the Pinocchio model wrapper, kinematic state, Jacobian and batched kernels."""
