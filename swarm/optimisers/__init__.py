"""The paper's swarm optimisers: particle swarm optimisation (Eqs. 2-3) and the artificial bee
colony (Eqs. 11-13), each ask/tell and ``minimize``.
"""
