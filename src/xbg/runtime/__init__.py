"""The 30 Hz runtime: policy runner, safety gate, pacing loop, robot backends.

Modules (imported explicitly; this package imports nothing heavy on its own):
``clock`` (pacing), ``backend`` (protocol + Observation), ``watchdog`` and ``gate`` (safety),
``runner`` (cached-feature inference), ``loop`` (the control loop), ``recorder``,
``stop`` (signals), ``sim_backend`` and ``yarp_backend``.
"""
