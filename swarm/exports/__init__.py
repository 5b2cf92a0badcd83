"""swarm.exports."""
