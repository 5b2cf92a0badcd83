"""trajopt.refinement."""
