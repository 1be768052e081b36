"""Deployment: a checkpoint's decision as one network (``DecisionNet``), its export
(``afst-export``) and a ROS-style laser-scan front end (``Planner``)."""

from afst_rl.deploy.planner import Command, LaserScan, Planner
from afst_rl.deploy.policy import DecisionNet, load_decision_net

__all__ = ["DecisionNet", "load_decision_net", "Planner", "LaserScan", "Command"]
