"""Scenarios with the paper's parameters and documented choices."""

from .example1 import Example1Config, example1_controller, run_example1

__all__ = ["Example1Config", "example1_controller", "run_example1"]
