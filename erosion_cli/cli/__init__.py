"""The command line: the typer application and erosion check."""
