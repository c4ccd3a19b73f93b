"""``python -m acm_tools.bench``: the ``acm-bench`` command."""

import sys

from acm_tools.bench.cli import main

sys.exit(main())
