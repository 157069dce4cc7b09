"""C source of the generated functions: the runtime's writer (``a4wd1_codegen.c_code``), one
definition of the prefixed symbols for the derivation and the runtime."""

from a4wd1_codegen.c_code import C_NAME, c_prefix, c_work, renamed, write_c

__all__ = ["C_NAME", "c_prefix", "c_work", "renamed", "write_c"]
