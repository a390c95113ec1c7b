"""drake-vs: visual servoing as Drake systems diagrams.

Layers (a module imports only its own layer or lower ones; tests/test_layers.py):
:mod:`drake_vs.core` (numpy math) < :mod:`drake_vs.perception` < :mod:`drake_vs.systems`
(LeafSystems) < :mod:`drake_vs.diagrams` (station and builders) < :mod:`drake_vs.app`
(scenario, runs, CLI).  See the README, "Architecture".
"""
__version__ = "0.1.0"
