import sys

from psmscene.cli import main

sys.exit(main())
