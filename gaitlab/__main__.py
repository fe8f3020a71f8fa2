"""``python -m gaitlab`` runs the CLI."""

import sys

from gaitlab.cli import main

sys.exit(main())
