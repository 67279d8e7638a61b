"""Phase space P(x, v, t) on a ring: the py-pde operators, PDE, solver and trackers
(:mod:`.phase_space`), the split-step transport at any CFL (:mod:`.splitting`), runs from a
configuration (:mod:`.run`), snapshots on disk (:mod:`.snapshots`), grid-error estimates
(:mod:`.errors`), and free cooling on the ring (:mod:`.cooling`, :mod:`.cooling_run`)."""
