"""`python -m services.dispatcher ...` = `tosmnav dispatcher ...`."""

from __future__ import annotations

import sys

from tosmnav.cli import main

if __name__ == "__main__":
    sys.exit(main(["dispatcher", *sys.argv[1:]]))
