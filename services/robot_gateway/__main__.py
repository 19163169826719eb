"""`python -m services.robot_gateway` = `tosmnav gateway`."""

from __future__ import annotations

import sys

from tosmnav.cmd_gateway import main

if __name__ == "__main__":
    sys.exit(main())
