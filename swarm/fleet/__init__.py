"""The members: the deconflicted dispatch from the bases to the stations, the separation
bookkeeping, and flying the trajectories in rotorpy.
"""
