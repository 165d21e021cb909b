# RL Baselines3 Zoo hyperparameters for the swm-gym ids (the hyperparameters of
# configs/ppo_swm.yaml; VecNormalize on the observations instead of the fixed layout scales):
#   python -m rl_zoo3.train --algo ppo --env SWM-v0 --gym-packages swm_gym \
#       --conf-file configs/rl_zoo/ppo.yml -f out/zoo
# Every env id has its block (the variants, `swm-gym list`, share SWM-v0's).
SWM-v0: &swm
  n_envs: 16
  n_timesteps: !!float 6e6
  policy: 'MlpPolicy'
  n_steps: 256
  batch_size: 1024
  gamma: 0.98
  gae_lambda: 0.95
  n_epochs: 10
  learning_rate: lin_3e-4
  clip_range: 0.2
  target_kl: 0.02
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  policy_kwargs: "dict(net_arch=[256, 256], log_std_init=-1.5, activation_fn=nn.Tanh)"
SWMTrack-v0: *swm
SWMPhysical-v0: *swm
SWMPhysical-v1: *swm
SWM-amp_0p05-v0: *swm
SWM-amp_0p2-v0: *swm
SWM-amp_0p5-v0: *swm
SWM-steps_0p5-v0: *swm
SWM-ou_0p5-v0: *swm
SWM-sine_2-20hz_0p5-v0: *swm
SWM-sine_60-120hz_0p5-v0: *swm
SWM-spin_93p75rpm-v0: *swm
SWM-spin_375rpm-v0: *swm
SWM-mismatch_10-v0: *swm
SWM-mismatch_30-v0: *swm
SWM-targets_15deg-v0: *swm
SWM-step_0-18deg-v0: *swm
SWM-control_0p25ms-v0: *swm
SWM-sensor_noise_0p05deg-v0: *swm
SWM-physical_amp_0p2-v0: *swm
SWM-physical_ideal_currents-v0: *swm
SWM-physical_latency-v0: *swm
SWM-physical_375rpm-v0: *swm
SWM-v1: *swm
SWMTrack-v1: *swm
SWM-amp_0p05-v1: *swm
SWM-amp_0p2-v1: *swm
SWM-amp_0p5-v1: *swm
SWM-steps_0p5-v1: *swm
SWM-ou_0p5-v1: *swm
SWM-sine_2-20hz_0p5-v1: *swm
SWM-sine_60-120hz_0p5-v1: *swm
SWM-spin_93p75rpm-v1: *swm
SWM-spin_375rpm-v1: *swm
SWM-mismatch_10-v1: *swm
SWM-mismatch_30-v1: *swm
SWM-targets_15deg-v1: *swm
SWM-step_0-18deg-v1: *swm
SWM-control_0p25ms-v1: *swm
SWM-sensor_noise_0p05deg-v1: *swm
