import sys

from babi.cli import main

sys.exit(main())
