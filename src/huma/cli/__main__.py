"""``python -m huma.cli ...`` (and ``torchrun -m huma.cli train rl ...``): the ``huma`` command."""

import sys

from huma.cli.main import main

sys.exit(main())
