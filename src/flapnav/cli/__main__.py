"""``python -m flapnav.cli``: the ``flapnav`` command."""

import sys

from flapnav.cli import main

sys.exit(main())
