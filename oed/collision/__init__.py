"""Collisions: the solids, the mesh check of a trajectory, and the capsule proxy the design keeps
above the margin (its cover and its CasADi rows)."""
