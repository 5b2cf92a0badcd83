"""trajopt.cost."""
