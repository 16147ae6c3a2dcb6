"""``python -m mmplan.bench`` — the benchmark and sweep commands (see mmplan.bench.cli)."""

import sys

from mmplan.bench.cli import main

if __name__ == "__main__":
    sys.exit(main())
