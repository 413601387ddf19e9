"""The analyses: functions of (loop model, actuation, inputs) returning typed results.

``velocity`` (loop Jacobian, rates, twists, mobility, admissible sets),
``closure`` (solve, assembly modes, tracking, paths), ``singularity``,
``interference`` (clearance), ``kinematics`` (placements) and ``workspace``
(sampling). Each runs on the engine of :mod:`lkm_pin.engine`.
"""
