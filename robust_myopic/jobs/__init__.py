"""Jobs behind the CLI subcommands (the CLI only parses arguments and calls these)."""

from .asteroid import asteroid_job
from .demo import demo_job
from .example1 import example1_job
from .validate import CONIC, validate_job

__all__ = ["CONIC", "asteroid_job", "demo_job", "example1_job", "validate_job"]
