"""One module per `forcetrace` subcommand: each defines ``register(subparsers)``."""
