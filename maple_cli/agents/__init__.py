"""Hierarchical SAC (MAPLE) and its baseline variants, with the replay buffer."""

from maple_cli.agents.buffer import ReplayBuffer
from maple_cli.agents.sac import VARIANTS, Agent, make_agent

__all__ = ["VARIANTS", "Agent", "ReplayBuffer", "make_agent"]
