"""Linear modes: the linearised operator L_k around the driven steady state (:mod:`.modes`) and
around the homogeneous cooling state, with the clustering instability (:mod:`.hcs`)."""
