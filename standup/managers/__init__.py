"""Managers: each one a loop over small registered terms (observation, reward, termination, event, curriculum,
command, action)."""

from standup.managers.action_manager import ActionManager
from standup.managers.command_manager import CommandManager
from standup.managers.curriculum_manager import CurriculumManager
from standup.managers.event_manager import EventManager
from standup.managers.observation_manager import ObservationManager
from standup.managers.reward_manager import RewardManager
from standup.managers.termination_manager import TerminationManager

__all__ = ["ActionManager", "CommandManager", "CurriculumManager", "EventManager", "ObservationManager", "RewardManager", "TerminationManager"]
