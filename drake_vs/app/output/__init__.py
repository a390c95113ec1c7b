"""The files a run writes: the atomic results folder (:mod:`.folder`), log.csv and summary.json
(:mod:`.results`), provenance, the plots, report.html, the diagram picture, the video and the
Meshcat drawing."""
