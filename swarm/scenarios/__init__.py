"""swarm.scenarios."""
