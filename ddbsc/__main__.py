"""``python -m ddbsc``: the same as the ``ddbsc`` command."""

import sys

from .cli import main

sys.exit(main())
