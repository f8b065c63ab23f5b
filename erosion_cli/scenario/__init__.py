"""The scenario file: its pydantic schema, messages naming file and field, the templates of erosion init, and the build from a scenario to the typed objects."""
