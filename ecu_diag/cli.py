"""ecu-diag: the diagnostic ECU's command line."""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="ecu-diag",
        description="Diagnostic ECU for the hybrid truck. Its commands (run, replay, "
                    "calibrate, evaluate, structure) come with the next releases.")
    parser.parse_args(argv)
    parser.print_help()
    return 0


if __name__ == "__main__":
    sys.exit(main())
