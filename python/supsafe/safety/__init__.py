"""The safety layer: viability kernels (parameters, build, files, cache) and the supervisor."""
