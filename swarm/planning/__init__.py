"""swarm.planning."""
