"""``python -m emcontact.cli``."""

import sys

from emcontact.cli.main import main

sys.exit(main())
