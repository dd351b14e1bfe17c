"""Vectorised pipelines for N vehicles at once.

:mod:`.pipeline`: hover -> linearise -> PBH -> LQR (:func:`~.pipeline.design_batch`), stages in
:mod:`.hover` (relaxed hover, linearisation), :mod:`.controllability` (PBH) and :mod:`.lqr`
(continuous LQR).  :mod:`.saturation`: -> ZOH -> discrete LQR -> Kalman -> Lyapunov -> saturation
probability (:func:`~.saturation.saturation_batch`), stages in :mod:`.discrete` (ZOH, DARE,
discrete LQR) and :mod:`.kalman` (Kalman filter, extended loop, Lyapunov equation).
"""
