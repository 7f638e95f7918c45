"""Hierarchical SAC (MAPLE) and its baseline variants, with the replay buffer."""

from maple_cli.agents.buffer import ReplayBuffer
from maple_cli.agents.sac import VARIANTS, Agent, entropy_targets, make_agent

__all__ = ["VARIANTS", "Agent", "ReplayBuffer", "entropy_targets", "make_agent"]
