"""Orchestrator (the pusupu command), scenarios, configuration, recorder and analysis for the pusupu graph."""
