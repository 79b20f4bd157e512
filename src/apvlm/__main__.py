"""``python -m apvlm``: the ``apvlm`` command."""

import sys

from apvlm.cli.main import main

sys.exit(main())
