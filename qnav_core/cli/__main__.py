"""``python -m qnav_core.cli``: the same as the ``qnav`` command."""

import sys

from . import main

sys.exit(main())
