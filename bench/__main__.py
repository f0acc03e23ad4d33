"""``python -m bench`` and the console script ``flatloops-bench``: :func:`run`."""

import signal
import sys


def run() -> int:
    """The command line's exit code, from loading the libraries to the end of the command."""
    # Ctrl-C while the libraries load: nothing was started. The signal is held until the imports
    # are done, since one that lands inside an extension module's initialisation surfaces as an
    # ImportError ("initialization failed") rather than as KeyboardInterrupt.
    pressed = []
    signal.signal(signal.SIGINT, lambda *_: pressed.append(True))
    try:
        from bench.cli import main
    except KeyboardInterrupt:
        pressed.append(True)
    except ImportError as exc:  # a library below the version flatloops needs: one line, exit 2
        if type(exc).__name__ != "DependencyTooOld":  # (flatloops.requirements)
            raise
        signal.signal(signal.SIGINT, signal.default_int_handler)
        print(f"bench: error: {exc}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGINT, signal.default_int_handler)
    if pressed:
        print("bench: interrupted", file=sys.stderr)
        return 130
    code = main()
    # The command is over and its files are written: a Ctrl-C now (during the interpreter's own
    # shutdown, joining pool threads) must not turn its exit code into a death by signal.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    return code


if __name__ == "__main__":
    sys.exit(run())
