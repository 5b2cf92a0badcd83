"""swarm.optimisers."""
