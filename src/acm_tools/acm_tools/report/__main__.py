"""``python -m acm_tools.report BAG ...``: the same as ``acm-report BAG ...``."""

import sys

from acm_tools.report.cli import main

sys.exit(main(sys.argv))
