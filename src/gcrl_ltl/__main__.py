"""``python -m gcrl_ltl ...`` is the ``gcrl-ltl`` command."""

import sys

from gcrl_ltl.commands.cli import main

sys.exit(main())
