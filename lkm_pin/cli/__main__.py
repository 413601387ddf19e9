"""``python -m lkm_pin.cli``: the ``lkm`` command."""

import sys

from . import main

sys.exit(main())
