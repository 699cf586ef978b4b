"""`python -m dummyarm`: the same CLI as the `dummyarm` command."""

import sys

from dummyarm.cli import main

sys.exit(main())
