# GENERATED FILE - DO NOT EDIT BY HAND.
# Written by derive (python -m derive --out generated), run by `make derive`
# from the SymPy derivation in derive/ (sympy 1.14.0, casadi 3.8.2).
"""Generated functions and docs of a4wd1_codegen (package data)."""
