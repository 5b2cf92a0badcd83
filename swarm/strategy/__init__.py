"""swarm.strategy."""
