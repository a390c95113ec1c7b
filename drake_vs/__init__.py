"""drake-vs: visual servoing as Drake systems diagrams.

Math layer (plain numpy): :mod:`camera`, :mod:`features`, :mod:`task`, :mod:`linalg`,
:mod:`gain`, :mod:`depth`, :mod:`ibvs`, :mod:`batch`.  Drake systems: :mod:`systems`,
the free-flying diagram :mod:`free_flying`.  Scenarios and runs: :mod:`scenario`,
:mod:`runner`, :mod:`cli`.
"""
__version__ = "0.1.0"
