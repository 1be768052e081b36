"""CleanRL-style PPO (after cleanrl/ppo_continuous_action.py) on the native gymnasium vector env.

    OMP_NUM_THREADS=1 .venv/bin/python experiments/cleanrl_ppo.py --total-timesteps 200000

The MDP view: every action lasts a fixed 0.4 s (CAMDRL's setting), the agent picks (v, omega),
and the advantage is ordinary GAE with gamma per decision. It shows the env as any gymnasium
user sees it: ``gymnasium.make_vec`` (one batched step for all robots), gymnasium's vector
wrappers (RecordEpisodeStatistics, action transform and clipping, reward normalisation) and a
single-file loop. The AFST method itself (SMDP, TP-space actions, EGAE) is ``afst-train``.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from torch.distributions import Normal

import afst_rl.envs  # noqa: F401  (registers afst_rl/Navigation-v0)
from afst_rl import keys
from afst_rl.envs import GYM_ID
from afst_rl.modules.networks import NavigationNet


@dataclass
class Args:
    seed: int = 0
    scenario: str = "sparse"
    duration: float = 0.4  # fixed action duration d [s]
    total_timesteps: int = 200_000
    learning_rate: float = 3e-4
    num_envs: int = 16
    num_steps: int = 128  # steps per env per rollout
    gamma: float = 0.99  # per decision
    gae_lambda: float = 0.95
    num_minibatches: int = 8
    update_epochs: int = 4
    clip_coef: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    threads: int = 1  # torch threads


def parse_args(argv: list[str] | None = None) -> Args:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    for name, value in vars(Args()).items():
        p.add_argument(f"--{name.replace('_', '-')}", type=type(value), default=value)
    return Args(**vars(p.parse_args(argv)))


def make_envs(args: Args) -> gym.vector.VectorEnv:
    """Native vector env; the agent's (v, omega) is driven for ``args.duration`` seconds."""
    envs = gym.make_vec(GYM_ID, num_envs=args.num_envs, scenario=args.scenario)
    envs = gym.wrappers.vector.RecordEpisodeStatistics(envs)
    low, high = envs.single_action_space.low[:2], envs.single_action_space.high[:2]
    d = np.float32(args.duration)
    envs = gym.wrappers.vector.TransformAction(
        envs,
        lambda a: np.concatenate([a, np.full((a.shape[0], 1), d, np.float32)], axis=1),
        single_action_space=gym.spaces.Box(low, high, dtype=np.float32),
    )
    envs = gym.wrappers.vector.ClipAction(envs)
    envs = gym.wrappers.vector.NormalizeReward(envs, gamma=args.gamma)
    return gym.wrappers.vector.ClipReward(envs, -10.0, 10.0)


def to_tensors(obs: dict) -> tuple[torch.Tensor, torch.Tensor]:
    return torch.as_tensor(obs[keys.LOCAL_MAP]), torch.as_tensor(obs[keys.GOAL])


class Agent(nn.Module):
    """Gaussian policy over (v, omega) and a value function, both local-map CNN + goal MLP."""

    def __init__(self) -> None:
        super().__init__()
        self.critic = NavigationNet(1)
        self.actor_mean = NavigationNet(2)
        with torch.no_grad():  # start by driving straight at half speed
            self.actor_mean.head.weight.mul_(0.01)
            self.actor_mean.head.bias.copy_(torch.tensor([0.3, 0.0]))
        self.actor_logstd = nn.Parameter(torch.full((1, 2), -1.0))

    def get_value(self, local_map, goal):
        return self.critic(local_map, goal)

    def get_action_and_value(self, local_map, goal, action=None):
        mean = self.actor_mean(local_map, goal)
        probs = Normal(mean, self.actor_logstd.expand_as(mean).exp())
        if action is None:
            action = probs.sample()
        return (
            action,
            probs.log_prob(action).sum(1),
            probs.entropy().sum(1),
            self.critic(local_map, goal).squeeze(-1),
        )


def train(args: Args) -> dict:
    """Run PPO for ``args.total_timesteps`` robot steps; returns the last iteration's stats."""
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    batch_size = args.num_envs * args.num_steps
    minibatch_size = batch_size // args.num_minibatches
    if minibatch_size < 1:
        raise ValueError(f"num_envs * num_steps ({batch_size}) must be >= num_minibatches")
    num_iterations = max(1, args.total_timesteps // batch_size)

    envs = make_envs(args)
    agent = Agent()
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)

    n, t_max = args.num_envs, args.num_steps
    maps = torch.zeros((t_max, n, *envs.single_observation_space[keys.LOCAL_MAP].shape))
    goals = torch.zeros((t_max, n, 2))
    actions = torch.zeros((t_max, n, 2))
    logprobs, rewards, dones, values = (torch.zeros((t_max, n)) for _ in range(4))

    global_step, start = 0, time.time()
    obs, _ = envs.reset(seed=args.seed)
    next_map, next_goal = to_tensors(obs)
    next_done = torch.zeros(n)
    returns_seen: list[float] = []
    stats: dict = {}
    for iteration in range(1, num_iterations + 1):
        for step in range(t_max):
            global_step += n
            maps[step], goals[step], dones[step] = next_map, next_goal, next_done
            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(next_map, next_goal)
            values[step], actions[step], logprobs[step] = value, action, logprob
            obs, reward, terminations, truncations, infos = envs.step(action.numpy())
            # NEXT_STEP autoreset: the step after a done is a reset; its reward (0) carries no
            # learning signal, and done marks where the bootstrapping chain breaks
            rewards[step] = torch.as_tensor(reward, dtype=torch.float32)
            next_done = torch.as_tensor(
                np.logical_or(terminations, truncations), dtype=torch.float32
            )
            next_map, next_goal = to_tensors(obs)
            if "episode" in infos:
                returns_seen += infos["episode"]["r"][infos["_episode"]].tolist()

        with torch.no_grad():  # GAE (per decision: the MDP view)
            next_value = agent.get_value(next_map, next_goal).squeeze(-1)
            advantages = torch.zeros_like(rewards)
            lastgaelam = torch.zeros(n)
            for t in reversed(range(t_max)):
                nextnonterminal = 1.0 - (next_done if t == t_max - 1 else dones[t + 1])
                nextvalues = next_value if t == t_max - 1 else values[t + 1]
                delta = rewards[t] + args.gamma * nextvalues * nextnonterminal - values[t]
                lastgaelam = delta + args.gamma * args.gae_lambda * nextnonterminal * lastgaelam
                advantages[t] = lastgaelam
            returns = advantages + values
            # A step that starts in a done state is the autoreset step: it is not an action.
            valid = (dones == 0).reshape(-1)

        b_maps, b_goals = maps.reshape(-1, *maps.shape[2:]), goals.reshape(-1, 2)
        b_actions, b_logprobs = actions.reshape(-1, 2), logprobs.reshape(-1)
        b_adv, b_returns = advantages.reshape(-1), returns.reshape(-1)
        b_inds = torch.nonzero(valid).squeeze(-1).numpy()
        mb = max(1, len(b_inds) // args.num_minibatches)
        clipfracs = []
        for _epoch in range(args.update_epochs):
            rng.shuffle(b_inds)
            for s in range(0, len(b_inds), mb):
                mb_inds = b_inds[s : s + mb]
                _, newlogprob, entropy, newvalue = agent.get_action_and_value(
                    b_maps[mb_inds], b_goals[mb_inds], b_actions[mb_inds]
                )
                logratio = newlogprob - b_logprobs[mb_inds]
                ratio = logratio.exp()
                with torch.no_grad():
                    approx_kl = ((ratio - 1) - logratio).mean()
                    clipfracs.append(((ratio - 1.0).abs() > args.clip_coef).float().mean().item())
                mb_adv = b_adv[mb_inds]
                mb_adv = (mb_adv - mb_adv.mean()) / (mb_adv.std(unbiased=False) + 1e-8)
                pg_loss = torch.max(
                    -mb_adv * ratio,
                    -mb_adv * torch.clamp(ratio, 1 - args.clip_coef, 1 + args.clip_coef),
                ).mean()
                v_loss = 0.5 * ((newvalue - b_returns[mb_inds]) ** 2).mean()
                entropy_loss = entropy.mean()
                loss = pg_loss - args.ent_coef * entropy_loss + v_loss * args.vf_coef
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                optimizer.step()

        sps = int(global_step / (time.time() - start))
        recent = returns_seen[-50:]
        stats = {
            "iteration": iteration,
            "global_step": global_step,
            "sps": sps,
            "episodes": len(returns_seen),
            "episodic_return": float(np.mean(recent)) if recent else float("nan"),
            "pg_loss": pg_loss.item(),
            "v_loss": v_loss.item(),
            "approx_kl": approx_kl.item(),
            "clipfrac": float(np.mean(clipfracs)),
        }
        print(
            f"iter {iteration}/{num_iterations} step {global_step} SPS {sps} "
            f"episodes {stats['episodes']} return(last 50) {stats['episodic_return']:.1f} "
            f"v_loss {stats['v_loss']:.3f} approx_kl {stats['approx_kl']:.4f}"
        )
    envs.close()
    return stats


if __name__ == "__main__":
    train(parse_args())
