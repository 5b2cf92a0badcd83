"""trajopt.motion."""
