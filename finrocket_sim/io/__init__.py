"""File formats: the rig log, and the comparison tables as Markdown, CSV and JSON text."""
