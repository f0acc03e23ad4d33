import signal
import sys

signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # `python -m bench ... | head` ends quietly
try:
    from bench.cli import main
except KeyboardInterrupt:  # Ctrl-C while the libraries load: nothing was started
    print("bench: interrupted", file=sys.stderr)
    sys.exit(130)
sys.exit(main())
