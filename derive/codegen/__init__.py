"""CasADi functions and C from a derivation: the common spec, the generic builders (a constrained
model, a free model), the RK4 step, the loops, the writer and the manifest. Nothing here knows a model."""
