"""Jobs behind the CLI subcommands (the CLI only parses arguments and calls these)."""

from .asteroid import asteroid_job
from .bench import FORMULATIONS as BENCH_FORMULATIONS
from .bench import BenchConfig, bench_job
from .campaign import campaign_job
from .compare import compare_job
from .demo import demo_job
from .example1 import example1_job
from .export import export_job
from .scenario import SCENARIOS, scenario_job
from .validate import CONIC, validate_job

__all__ = [
    "BENCH_FORMULATIONS",
    "CONIC",
    "SCENARIOS",
    "BenchConfig",
    "asteroid_job",
    "bench_job",
    "campaign_job",
    "compare_job",
    "demo_job",
    "example1_job",
    "export_job",
    "scenario_job",
    "validate_job",
]
