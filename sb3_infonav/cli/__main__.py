"""``python -m sb3_infonav.cli``: the same as the ``sb3-infonav`` command."""

import sys

from sb3_infonav.cli import main

sys.exit(main())
