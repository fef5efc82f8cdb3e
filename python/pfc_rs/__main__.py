"""``python -m pfc_rs`` is the ``pfc`` command."""

import sys

from pfc_rs.cli import main

sys.exit(main())
