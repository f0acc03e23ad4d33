import signal
import sys

# Ctrl-C while the libraries load: nothing was started. The signal is held until the imports
# are done, since one that lands inside an extension module's initialisation surfaces as an
# ImportError ("initialization failed") rather than as KeyboardInterrupt.
_pressed = []
signal.signal(signal.SIGINT, lambda *_: _pressed.append(True))
try:
    from bench.cli import main
except KeyboardInterrupt:
    _pressed.append(True)
signal.signal(signal.SIGINT, signal.default_int_handler)
if _pressed:
    print("bench: interrupted", file=sys.stderr)
    sys.exit(130)
code = main()
# The command is over and its files are written: a Ctrl-C now (during the interpreter's own
# shutdown, joining pool threads) must not turn its exit code into a death by signal.
signal.signal(signal.SIGINT, signal.SIG_IGN)
sys.exit(code)
