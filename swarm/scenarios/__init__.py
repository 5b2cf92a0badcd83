"""The input: scenarios (built-ins, TOML/JSON files, random ones), their georeference on real
ground, the grid their fires burn on, and the one scenario error.
"""
