"""``python -m kinsmooth``: the command line, as ``kinsmooth`` (:func:`kinsmooth.cli.main`)."""

import sys

from .cli import main

sys.exit(main())
