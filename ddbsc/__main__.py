"""``python -m ddbsc``: the same as the ``ddbsc`` command."""

import sys

try:
    from .cli import main
except KeyboardInterrupt:  # Ctrl-C before the command could set its handlers
    print("\ninterrupted", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
