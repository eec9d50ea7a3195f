import sys

from haptics.cli import main

sys.exit(main())
