"""The 30 Hz runtime: policy runner, safety gate, pacing loop, robot backends.

Modules (imported explicitly; this package imports nothing heavy on its own):
``clock`` (pacing), ``backend`` (the protocol), ``watchdog`` and ``gate`` (safety),
``runner`` (cached-feature inference), ``walking_split`` (a walking network's walking values),
``policy_spec`` (the policy file), ``loop`` (the one control loop), ``session`` (``xbg run``),
``recorder``, ``stop`` (signals), ``sim_backend`` and ``yarp_backend``. The types they share
(observation, runner frame, command, policy) are ``xbg.spec.control``.
"""
