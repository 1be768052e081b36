"""Training: one trainer per algorithm over a shared run module.

``train.py`` (entry point: config and trainer of each ``algorithm``) -> ``ppo.py`` (PPO + EGAE,
:class:`PPOConfig`, its learner) and ``dqn.py`` (SDDQN, :class:`DQNConfig`, its learner) ->
``loop.py`` (the epoch skeleton both plug into) -> ``run.py`` (shared settings, run folder,
epoch bookkeeping), ``collect.py`` (collectors), ``factory.py`` (envs), ``logging.py``,
``seeding.py``. ``cli.py`` is afst-train. Checkpoints are :mod:`afst_rl.checkpoint` (below
training: the deploy path reads them too).
"""
