"""The ``ferl`` command line."""

import argparse
import sys

__all__ = ["main"]


def main(argv=None):
    """Entry point of ``ferl``.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (``sys.argv[1:]`` by default).

    Returns
    -------
    int
        Exit status.
    """
    parser = argparse.ArgumentParser(prog="ferl", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="short demo of the pipeline: a figure and a table")
    demo.add_argument("--out", default="out/demo", help="output folder")
    args = parser.parse_args(argv)
    if args.command == "demo":
        from .experiments.demo import run_demo

        run_demo(args.out)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
