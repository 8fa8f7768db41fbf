"""``python -m mjfuzzy.cli``: the same as the ``mjfuzzy`` command (``--update-docs``
reruns itself this way on the pinned floating-point path)."""

import sys

from . import main

sys.exit(main())
