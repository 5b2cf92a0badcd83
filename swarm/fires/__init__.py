"""swarm.fires."""
