"""What a path must keep: the workspace, the clearance margin, a fixed wing's envelope, the
environment they make, the independent dense check (Eqs. 5-7, ``trajopt.check``) and
straight-segment routes.
"""
