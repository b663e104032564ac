"""Control layer: tasks, the two task mergers (NSB, HQP) and the low-level loop.

================  ============================================================
``tasks/``        one task per module: sigma, Jacobian, desired rate
``merger``        :class:`VelocityLimits`, :class:`MergeResult`, :class:`Merger`
``nsb``           the paper's analytic null-space merger
``hqp/``          the lexicographic QP hierarchy, its backends and fallback chain
``linalg``        damped pseudo-inverses and null-space projectors
``lowlevel``      heading/course autopilot and surge loop (thrusters + rudder)
================  ============================================================

Depends on :mod:`hqp_caging.interfaces` only. Import the submodules you use:
this package's ``__init__`` loads none of them (``hqp`` loads the QP solvers).
"""
