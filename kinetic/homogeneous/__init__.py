"""The homogeneous equation dP/dt = B P + Q(P, P): time stepping (:mod:`.solver`), the steady
state with its error estimates (:mod:`.steady`), Newton's method on the discrete equation
(:mod:`.newton`), and free cooling (tau = inf): the scaled equation and the homogeneous cooling
state (:mod:`.cooling`) and free-cooling runs (:mod:`.cooling_run`)."""
