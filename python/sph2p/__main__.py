"""``python -m sph2p``: the same as the ``sph2p`` command."""

import sys

from .cli import main

sys.exit(main())
