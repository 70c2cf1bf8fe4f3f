"""The presentation layer: text tables for the terminal, plots, and the HTML report."""
