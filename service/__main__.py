"""``python -m service``: the command line (:mod:`service.app.cli`)."""

import sys

from service.app.cli import main

sys.exit(main())
