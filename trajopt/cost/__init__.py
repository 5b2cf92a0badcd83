"""The leg's objective for the PSO: length plus the constraint penalty (Eqs. 2-10), in numpy and
fused into one compiled pass.
"""
