"""Fluctuating kinetic theory: the linear noise approximation and the mean shift around the
driven steady state (:mod:`.lna`) and S(k, s) in the homogeneous cooling state (:mod:`.hcs`)."""
