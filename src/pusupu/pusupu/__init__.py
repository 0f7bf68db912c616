"""The pusupu Python API (import pusupu) and the pusupu command, argparse over that API."""
