"""Layer 5, the application: the scenario schema and loader, the scenario-to-objects builders,
runs, comparison, analysis, results files, plots and the CLI."""
