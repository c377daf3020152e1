"""``python -m agents leader|follower --id I --run R --scenario FILE --connect ENDPOINT``."""

import sys

from agents import parent_watch

parent_watch.arm_from_environment()  # first: a robot started by `up` ends when `up` is gone

from agents.cli import main  # noqa: E402 (after the parent watch, before the slow imports)

sys.exit(main())
