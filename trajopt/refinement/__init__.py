"""Refinement of a seed path into a locally optimal, verified one: the shared driver, the
CasADi/IPOPT NLP and the convex SCP, the registry by name, starts, the multi-start driver and
the along-track pass on a DEM. The public names are gathered in ``trajopt.refinement.refine``.
"""
