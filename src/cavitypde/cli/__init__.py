"""The ``cavitypde`` command line: one module per subcommand (``add_args(parser)``, ``run(args)``)."""
