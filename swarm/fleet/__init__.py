"""swarm.fleet."""
