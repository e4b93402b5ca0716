"""The CLI's subcommands: one module each, exposing ``register(subparsers)``."""
