"""The analysis layer: velocity, statics, singularity, sweeps, the full analysis, each on a model."""
