import sys

try:
    from .cli import entry
except KeyboardInterrupt:  # Ctrl-C while the command line itself is imported
    import os

    print("sheetlab: interrupted", file=sys.stderr, flush=True)
    os._exit(130)  # as cli.entry: finalization must not deliver the interrupt again

entry()
