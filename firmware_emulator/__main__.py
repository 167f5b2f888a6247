"""``python -m firmware_emulator --pty --log FILE``: the chip and body on a pty."""

import sys

from firmware_emulator.cli import main

sys.exit(main())
