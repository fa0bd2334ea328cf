import sys

from missionsim.cli import main

sys.exit(main())
