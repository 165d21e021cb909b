"""The task layer: the SWM-v0 task on a batch of motors and its Gymnasium shells.

- :mod:`~swm_gym.envs.layout`: the declared observation / info layout (one source)
- :mod:`~swm_gym.envs.config`: :class:`TaskConfig`, the validated env options
- :mod:`~swm_gym.envs.task`: :class:`SWMBatch`, resets, random draws, the kernel call
- :mod:`~swm_gym.envs.task_kernel`: the compiled task step (named inputs and outputs)
- :mod:`~swm_gym.envs.disturbances`: seeded external-torque disturbances
- :mod:`~swm_gym.envs.render`: headless rendering
- :mod:`~swm_gym.envs.gym_envs`: ``SWMEnv`` and ``SWMVectorEnv`` (Gymnasium)
- :mod:`~swm_gym.envs.sb3`: the SB3 VecEnv adapter (train extra)
"""

from swm_gym.envs.gym_envs import SWMEnv, SWMVectorEnv, nominal_params, true_state

__all__ = ["SWMEnv", "SWMVectorEnv", "nominal_params", "true_state"]
