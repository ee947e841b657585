"""sympy derivations of the paper's equations: the single source of truth for every formula.

``python -m derivations`` (``make derive``) writes ``formation/_generated/`` from these modules.
Nothing in ``formation`` imports this package at runtime.
"""
