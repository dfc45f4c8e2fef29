"""``python -m hyper_trainers.cli`` is ``hyper-train``."""

import sys

from hyper_trainers.cli import main

sys.exit(main())
