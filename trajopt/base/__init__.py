"""The vocabulary every layer above uses: errors, the one ``Status``, ``SolverResult``, the
shared defaults, cubic B-splines and paths (Eqs. 4, 8-10), and the lazy façade helper.
Imports nothing of ``trajopt`` above it (docs/architecture.md, "Layers").
"""
