"""Command-line tools built on the harness and the core."""
