"""swarm.show."""
