"""The model layer: URDF canonicalisation, the model registry, and the kinematic tree (no Pinocchio)."""
