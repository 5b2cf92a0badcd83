"""trajopt.feasibility."""
