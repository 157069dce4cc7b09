"""Build-time derivation of the A4WD1 model (SymPy); the only package that imports SymPy.

Entry point: ``python -m derive --out generated`` (``make derive``). ``derive/core``: the
generic mechanics; ``derive/codegen``: the generic code generation; ``derive/models``: one
folder per model (and the AL5A component), and the registry.
"""
