"""Subcommands of ``./hierplan``; each module defines ``register(subparsers)``."""
