"""`python -m services.perception ...` = `tosmnav perception ...`."""

from __future__ import annotations

import sys

from tosmnav.cli import main

if __name__ == "__main__":
    sys.exit(main(["perception", *sys.argv[1:]], own_process=True))
