"""Exceptions of the runtime."""


class InputError(ValueError):
    """Bad input: the message names the value and the rule it breaks (CLI exit status 2)."""


class SimulationError(RuntimeError):
    """A simulation stopped: the message gives the time and the cause."""


class StaleArtifactError(RuntimeError):
    """Generated files missing, stale or corrupted: run ``make derive``."""
