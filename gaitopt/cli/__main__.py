"""``python -m gaitopt.cli ...`` is the ``gaitopt`` command."""

import sys

from gaitopt.cli.commands import main

sys.exit(main())
