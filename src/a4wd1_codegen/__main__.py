"""``python -m a4wd1_codegen`` and the ``a4wd1`` command: the command-line interface.

The entry point loads the CLI (and with it the runtime and CasADi, a second or more on a busy
machine) only after it has put a handler on Ctrl-C and SIGTERM, so that a signal that arrives
while the modules load ends the command as it would a run: one line and the status 130 or 143,
no traceback.
"""

from __future__ import annotations

import signal
import sys

EXIT = {signal.SIGINT: (130, "interrupted"), signal.SIGTERM: (143, "terminated")}


def _while_loading(signum: int, frame: object) -> None:
    code, word = EXIT[signal.Signals(signum)]
    sys.stderr.write(f"a4wd1: {word}\n")
    sys.stderr.flush()
    raise SystemExit(code)


def run() -> int:
    """Load the command line with the signals handled, then run it."""
    previous = {sig: signal.signal(sig, _while_loading) for sig in EXIT}
    from .cli import main  # the entry point: loaded here, under the handlers above

    for sig, handler in previous.items():
        signal.signal(sig, handler)
    return main()


if __name__ == "__main__":
    sys.exit(run())
