"""Missions out to flight software: QGC WPL, QGroundControl ``.plan``/``.params``, GeoJSON,
CSV, and the autopilots' rules they keep to.
"""
