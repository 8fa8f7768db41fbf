"""``python -m mjfuzzy``: the same as the ``mjfuzzy`` command."""

import sys

from .cli import main

sys.exit(main())
