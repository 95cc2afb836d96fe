"""The ``stewart-sim`` command line and its subcommands."""
