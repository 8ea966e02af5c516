"""``python -m ddbsc.cli``: the same as the ``ddbsc`` command."""

import sys

from . import main

sys.exit(main())
