"""`sitl --instance I`: one PX4-style simulated vehicle (the MAVLink process comes with the sitl issue)."""
from __future__ import annotations

import argparse

from sitl.errors import UserError, run_cli


def main(argv=None) -> int:
    def _main(args_list):
        p = argparse.ArgumentParser(prog="sitl", description=__doc__)
        p.add_argument("--instance", type=int, default=0, help="instance number I (ports 18570+I, 14580+I)")
        p.add_argument("--debug", action="store_true", help="show tracebacks")
        p.parse_known_args(args_list)
        raise UserError("the MAVLink vehicle process is not yet implemented (sitl issue)")
    return run_cli("sitl", _main, argv)
