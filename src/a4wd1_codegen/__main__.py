"""``python -m a4wd1_codegen``: the command-line interface."""

import sys

from .cli import main

sys.exit(main())
