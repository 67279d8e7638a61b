"""Isotropic homogeneous states in d = 2 and 3 velocity dimensions: the state f(|v|) on a grid
of speeds (:mod:`kinetic.isotropic.operators`) and its driven and cooling states
(:mod:`kinetic.isotropic.steady`)."""
