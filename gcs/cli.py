"""`gcs`: operator commands for a running fleet (status, offsets, wind, vehicle commands)."""
from __future__ import annotations

import argparse

from sitl.errors import UserError, run_cli


def main(argv=None) -> int:
    def _main(args_list):
        p = argparse.ArgumentParser(prog="gcs", description=__doc__)
        p.add_argument("command", nargs="?", help="status, offset, formation, wind, trajectory, arm, ...")
        p.add_argument("--debug", action="store_true", help="show tracebacks")
        p.parse_known_args(args_list)
        raise UserError("not yet implemented (gcs issue)")
    return run_cli("gcs", _main, argv)
