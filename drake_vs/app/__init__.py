"""Layer 5, the application: the scenario files (:mod:`.scenario`: schema, loader, ranges),
the files a run writes (:mod:`.output`: results folder, results files, plots, report, video,
Meshcat drawing), ``drake-vs campaign`` (:mod:`.campaign`), and the flat modules: the
scenario-to-objects builders, runs, comparison, analysis, calibration, training and the CLI."""
