"""Estimators: what the controller needs that no sensor measures directly.

``registry.make_estimator(name, setup)`` gives one of ``ekf`` (``ekf.EkfEstimator``: filterpy EKF
on the rigid-body model, the default), ``px4`` or ``fd`` (``baselines``), all behind the
``common.Estimator`` interface: ``update(t_s, gyro, accel, q, v_body, torque_nm, thrust_n)``
returns an ``Estimate`` (w_body, w_dot_body, v_dot_body) and ``counters`` tells what was refused.
"""
