"""The task layer: the SWM task on a batch of motors and its Gymnasium shells.

- :mod:`~swm_gym.envs.task_options`, :mod:`~swm_gym.envs.options`: the env options, each
  declared once; :mod:`~swm_gym.envs.config`: :class:`TaskConfig`, their validation
- :mod:`~swm_gym.envs.layout`: the declared observation / info layout (one source)
- :mod:`~swm_gym.envs.task`: :class:`SWMBatch`, resets, random draws, the kernel call;
  :mod:`~swm_gym.envs.task_arrays`: the named arrays the compiled step reads and writes;
  :mod:`~swm_gym.envs.spin_schedule`: the spin-up and the warm start
- :mod:`~swm_gym.envs.actuation`, :mod:`~swm_gym.envs.reward`: the action-to-command mapping,
  the reward and termination stages (numpy references)
- the compiled twins (``x_nb`` beside ``x``): :mod:`~swm_gym.envs.task_nb` (the task step),
  :mod:`~swm_gym.envs.layout_nb`, :mod:`~swm_gym.envs.reward_nb`,
  :mod:`~swm_gym.envs.spin_schedule_nb`, :mod:`~swm_gym.envs.disturbances_nb`
- :mod:`~swm_gym.envs.disturbances`: seeded external-torque disturbances;
  :mod:`~swm_gym.envs.streams`, :mod:`~swm_gym.envs.seeding`: random streams and seeds
- :mod:`~swm_gym.envs.gym_envs`: ``SWMEnv``; :mod:`~swm_gym.envs.vector_env`:
  ``SWMVectorEnv`` (Gymnasium); :mod:`~swm_gym.envs.shell`: what the two share;
  :mod:`~swm_gym.envs.render`: headless rendering
- :mod:`~swm_gym.envs.sb3`: the SB3 VecEnv adapter (train extra)
"""

from swm_gym.envs.gym_envs import SWMEnv, SWMVectorEnv, nominal_params, true_state

__all__ = ["SWMEnv", "SWMVectorEnv", "nominal_params", "true_state"]
