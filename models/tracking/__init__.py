"""Scenario 3: a swarm of personality-driven robots locating a target (sec. 4.5, Algorithm 4)."""

from models.tracking.agents import Robot, RobotState
from models.tracking.model import READINGS, SHOT_MODELS, Reading, TargetTrackingModel

__all__ = ["READINGS", "SHOT_MODELS", "Reading", "Robot", "RobotState", "TargetTrackingModel"]
