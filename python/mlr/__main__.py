"""python -m mlr: the same as the mlr command."""

import sys

from mlr.cli import main

sys.exit(main())
