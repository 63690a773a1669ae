"""The bottom layer, imported by every other: errors, settings, safe outputs, bundled files,
the terminal's progress bar. It imports nothing of qnav's."""
