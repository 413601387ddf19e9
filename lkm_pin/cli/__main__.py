"""``python -m lkm_pin.cli``: the ``lkm`` command."""

from . import run

run()
