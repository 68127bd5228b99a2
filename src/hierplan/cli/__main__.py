"""``python -m hierplan.cli``."""

from __future__ import annotations

import sys

from hierplan.cli import main

if __name__ == "__main__":
    sys.exit(main())
