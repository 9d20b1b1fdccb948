"""``python -m emcontact``."""

import sys

from emcontact.cli.main import main

sys.exit(main())
