"""Training: one trainer per algorithm over a shared run module.

``train.py`` (entry point: config and trainer of each ``algorithm``) -> ``ppo.py`` (PPO + EGAE,
:class:`PPOConfig`) and ``dqn.py`` (SDDQN, :class:`DQNConfig`) -> ``run.py`` (shared settings,
run folder, epoch bookkeeping), ``collect.py`` (collectors), ``factory.py`` (envs),
``checkpoint.py``, ``logging.py``, ``seeding.py``. ``cli.py`` is afst-train.
"""
