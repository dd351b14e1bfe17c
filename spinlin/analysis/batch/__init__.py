"""Vectorised pipelines: hover -> linearise -> PBH -> LQR (:mod:`.pipeline`) and
-> Kalman -> Lyapunov -> saturation probability (:mod:`.saturation`) for N vehicles at once."""
