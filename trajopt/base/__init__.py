"""trajopt.base."""
