"""swarm.runtime."""
