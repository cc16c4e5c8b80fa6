"""The simulator side: the truth (plants, gravity, shapes), observation errors, the loop, records.

Nothing here is visible to the controller: the controller side never imports
``robust_myopic.sim``, and ``sim`` never imports ``robust_myopic.solvers``.
"""
