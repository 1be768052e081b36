# @package _global_
# Paper preset: the appendix's Table 1 is Spinning Up's PPO (its argument names and values), so
# this is Spinning Up's ppo() with the appendix's values; each choice and its source:
# - 2000 decisions per epoch (steps_per_epoch), about 1100 epochs (the paper's ~10 h on a GPU
#   workstation); episode limit 200 decisions is the env's (max_ep_len).
# - pi lr 3e-4, vf lr 1e-3; clip 0.2 (the default clip_epsilon); gamma 0.975 per second and
#   lambda 0.95 (appendix D; gamma is the method's, conf/method/afst.yaml).
# - train_pi_iters = train_v_iters = 80 full-batch steps: the 80 policy steps are a ceiling,
#   stopped once the full-batch approx KL passes 1.5 x target_kl (Spinning Up's default 0.01).
# - advantages standardised over the whole buffer; the critic regresses the discounted
#   rewards-to-go (Monte-Carlo, V bootstraps only where a trajectory is cut) by squared error;
#   no entropy term, no gradient clipping; log-std initialised at -0.5 (Spinning Up's MLP
#   actor). Sources: spinup/algos/pytorch/ppo/ppo.py and core.py.
num_envs: 20
frames_per_batch: 2000
total_frames: 2200000
max_wall_time: null
policy_lr: 3.0e-4
value_lr: 1.0e-3
policy_iters: 80
value_iters: 80
minibatch_size: 0
target_kl: 0.01
advantage_norm: buffer
critic_loss: l2
value_target: mc
max_grad_norm: null
entropy_coeff: 0.0
init_log_std: -0.5
