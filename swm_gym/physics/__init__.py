"""The physics core: pure, batch-first numpy functions of (state, input, params), and their
compiled (numba) transcription. Nothing here knows about tasks, policies or Gymnasium.

- :mod:`~swm_gym.physics.params`: frozen parameter dataclasses, presets ``default()``, ``paper()``
- :mod:`~swm_gym.physics.loader`: parameters from nested dicts / YAML (unknown keys rejected)
- :mod:`~swm_gym.physics.geometry`: quaternions, rotation matrices, XYZ / ZYZ Euler angles
- :mod:`~swm_gym.physics.torque_curve`: the pole-pair torque curve f(phi) (shipped as data)
- :mod:`~swm_gym.physics.calibration`: how the calibrated curve is derived (a build step)
- :mod:`~swm_gym.physics.torque`: torque matrix K(R), forward / inverse torque, stiffness
- :mod:`~swm_gym.physics.dynamics`: quaternion rigid-body dynamics and RK4 integration
- :mod:`~swm_gym.physics.lagrangian`: the corrected Euler-angle Lagrangian (eq. 8)
- :mod:`~swm_gym.physics.switching`: the switching spin law (eq. 11, Tables 1, 4, 5)
- :mod:`~swm_gym.physics.spin`: open-loop spin runs (held / lost)
- the compiled twins (numba), each ``x_nb`` beside its reference ``x``:
  :mod:`~swm_gym.physics.geometry_nb`, :mod:`~swm_gym.physics.torque_nb`,
  :mod:`~swm_gym.physics.dynamics_nb`, :mod:`~swm_gym.physics.electrical_nb`,
  :mod:`~swm_gym.physics.lagrangian_nb`, :mod:`~swm_gym.physics.allocation_nb`;
  :mod:`~swm_gym.physics.binding` calls them (floating-point flags, threading)
- :mod:`~swm_gym.physics.magnetics`: first-principles f(phi) with magpylib (offline only)
- :mod:`~swm_gym.physics.paper_numbers`: the paper's tables and eigenvalues from the model
"""

# numba's cache keyed on every compiled source of the package, before any kernel is decorated
# (physics.numba_cache: an edit of one file must not leave stale code cached for another)
from swm_gym.physics.numba_cache import install as _install_numba_cache

_install_numba_cache()
# a line on stderr while a kernel compiles (physics.compile_notice)
from swm_gym.physics.compile_notice import install as _install_compile_notice  # noqa: E402

_install_compile_notice()
