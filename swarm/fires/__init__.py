"""Fire assessment (Eqs. 14-16: A_f, S_f, F) and the fleet's allocation to the fires (Eq. 12),
cross-checked by integer programmes.
"""
