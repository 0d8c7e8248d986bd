import sys

try:
    from .cli import entry
except KeyboardInterrupt:  # Ctrl-C while the command line itself is imported
    print("sheetlab: interrupted", file=sys.stderr)
    sys.exit(130)

entry()
