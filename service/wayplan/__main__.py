import sys

from wayplan.cli import main

sys.exit(main())
