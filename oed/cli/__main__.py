"""``python -m oed.cli``: the same as the ``oed`` command."""

import sys

from oed.cli import main

sys.exit(main())
