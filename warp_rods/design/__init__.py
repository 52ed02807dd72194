"""Design tools on top of the solver: workspace maps by continuation (`workspace`, with the shard
results in `workspace_map` and the reachable-set shapes in `workspace_shape`), equilibrium
sensitivities from the converged factor (`sensitivity`) and inverse design (`inverse`)."""
