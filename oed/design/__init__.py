"""The design NLP and its multistart: the problem, joint and task space, node maps, the criterion's
epigraph, nuisance marginalisation, limits, Ipopt, refinement, the prior, and the dense sampling
and checks the refinement uses."""
