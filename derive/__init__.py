"""Build-time derivation of the A4WD1 model (SymPy); the only package that imports SymPy.

Entry point: ``python -m derive --out generated`` (``make derive``).
"""
