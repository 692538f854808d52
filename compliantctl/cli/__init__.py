"""Command-line interface: ``compliantctl <command>`` (one module per command)."""
