"""``python -m relightviewer`` is the same as the ``relightviewer`` command."""

import sys

from relightviewer.cli import main

sys.exit(main())
