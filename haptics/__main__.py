import signal
import sys

try:
    from haptics.cli.main import main
except KeyboardInterrupt:  # Ctrl-C while the interpreter imports the command line
    print("haptics: interrupted", file=sys.stderr)
    sys.exit(128 + signal.SIGINT)

sys.exit(main())
