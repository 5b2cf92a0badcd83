"""Time along a path: the vehicle, the minimum-time speed profile, trajectories and their limits,
wind and propulsion energy.
"""
