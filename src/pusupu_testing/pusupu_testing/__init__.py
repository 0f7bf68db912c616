"""Test support for the pusupu packages: shared fixtures, builders and helper programs (not imported by product code)."""
