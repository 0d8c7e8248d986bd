"""Subcommands of the sheetlab command line (one module each)."""
