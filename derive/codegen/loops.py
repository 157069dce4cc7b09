"""The loops the runtime assembles on first use: the runtime's builders (``a4wd1_codegen.loops``),
one definition for the derivation and the runtime."""

from a4wd1_codegen.loops import CHUNK, SIGNAL_DOC, SIGNAL_SIZE, SIGNAL_TERMS, build_chunk, build_signal_chunk

__all__ = ["CHUNK", "SIGNAL_DOC", "SIGNAL_SIZE", "SIGNAL_TERMS", "build_chunk", "build_signal_chunk"]
