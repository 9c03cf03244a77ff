"""``python -m filtered_ik``: the ``filtered-ik`` command line."""

import sys

from .cli import main

sys.exit(main())
