"""``python -m orchestrator <command>``: see ``python -m orchestrator --help``."""

import sys

from agents import parent_watch

parent_watch.arm_from_environment()  # first: a router or recorder started by `up` ends when `up` is gone

from orchestrator.cli import main  # noqa: E402 (after the parent watch, before the slow imports)

sys.exit(main())
