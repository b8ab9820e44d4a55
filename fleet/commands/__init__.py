"""Subcommands of the `fleet` CLI, one module each."""
