"""trajopt.terrains."""
