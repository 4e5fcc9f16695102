"""Scripted evaluation (``uav-eval``): the thesis's metrics, parallel runs, tables and plots."""

from uav_lerobot.evaluation.checkpoint import load_checkpoint_pilot
from uav_lerobot.evaluation.config import EvalConfig, EvalPlan, PolicyArgs, plan_evaluation
from uav_lerobot.evaluation.metrics import EpisodeRecord, GroupSummary, summarize
from uav_lerobot.evaluation.pipeline import evaluate, write_outputs
from uav_lerobot.evaluation.policies import BUILTIN_POLICIES, PolicySpec, RandomPilot

__all__ = [
    "BUILTIN_POLICIES",
    "EpisodeRecord",
    "EvalConfig",
    "EvalPlan",
    "GroupSummary",
    "PolicyArgs",
    "PolicySpec",
    "RandomPilot",
    "evaluate",
    "load_checkpoint_pilot",
    "plan_evaluation",
    "summarize",
    "write_outputs",
]
