"""``python -m poem.cli``: the ``poem`` command."""

import sys

from poem.cli import main

sys.exit(main())
