"""Reference controllers: batched policies that know the nominal model and the env's public
task options only (never the randomized plant, never privileged ``info`` keys).

- :mod:`~swm_gym.control.context`: what a controller may know, the observation unpacking,
  the allocation and the action <-> torque mapping shared with the env
- :mod:`~swm_gym.control.open_loop`: the OL inclination law (exact inverse and Fourier fit)
- :mod:`~swm_gym.control.observer`: the high-gain observer
- :mod:`~swm_gym.control.feedback`: PD / PID with the paper's structure or predictive torque
- :mod:`~swm_gym.control.registry`: controllers by name
"""
