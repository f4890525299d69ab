"""``python -m crashfmu.cli``: the ``crashfmu`` command."""

import sys

from . import main

sys.exit(main())
