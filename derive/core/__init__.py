"""The generic mechanics: the shared symbols, simplification, SymPy -> CasADi, Lagrange's
equations, the constrained reduction and the free derivation. Nothing here knows a model."""
