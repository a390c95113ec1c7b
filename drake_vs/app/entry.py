"""The ``drake-vs`` console script: a Ctrl-C while the package is still importing (pydrake,
OpenCV: a second or more) ends with the interrupted message and exit code 130, not a
traceback; from :func:`drake_vs.app.cli.main` on, Ctrl-C is a KeyboardInterrupt that the
command handles (an earlier results folder is left untouched)."""
from __future__ import annotations

import os
import signal
import sys

MESSAGE = "drake-vs: interrupted (no results written; an earlier results folder is untouched)\n"


def _interrupted_while_importing(signum, frame):
    os.write(2, MESSAGE.encode())
    os._exit(130)               # nothing is written before the command runs: nothing to clean up


def main() -> int:
    previous = signal.signal(signal.SIGINT, _interrupted_while_importing)
    from drake_vs.app import cli
    signal.signal(signal.SIGINT, previous)
    try:
        return cli.main()
    except KeyboardInterrupt:   # before the command's own handling (parsing the command line)
        sys.stderr.write(MESSAGE)
        return 130


if __name__ == "__main__":
    sys.exit(main())
