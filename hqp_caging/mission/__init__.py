"""Mission layer: what one vessel decides each tick, on its own belief.

================  ============================================================
``config``        the supervisor's gains, thresholds and judgement tuning
``supervisor``    the finite-state machine: configuration, state, one handler
                  per phase, the dispatcher ``Supervisor``
``agent``         one vessel's tick: belief -> supervisor -> merger -> command
``peer``          the latest valid peer message, as the supervisor sees it
``tracking``      the active target's fixes filtered and extrapolated
================  ============================================================

Depends on :mod:`hqp_caging.interfaces` and :mod:`hqp_caging.control`; the
simulator and the real boats both run it.
"""
