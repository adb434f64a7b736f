import sys

from pgexplore.cli import main

sys.exit(main())
