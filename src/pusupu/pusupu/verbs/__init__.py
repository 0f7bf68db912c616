"""The subcommands of ``pusupu``, one module each: ``register(subparsers)`` adds its
arguments, ``main(args)`` calls one library function and prints what it returned."""
