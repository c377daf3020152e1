"""The exit codes of every command and process of the swarm, by name.

:class:`ExitCode` is an :class:`enum.IntEnum`: a member is the plain integer to ``sys.exit``,
``os._exit`` and ``==`` (``ExitCode.FAULT == 3``), and prints as that integer.
"""

from __future__ import annotations

import enum

__all__ = ["ExitCode"]


class ExitCode(enum.IntEnum):
    """What a command's (or an agent process's) exit status means.

    =====  ===========  ===================================================================
    code   name         meaning
    =====  ===========  ===================================================================
    0      OK           done (for ``up``: the numbers are a result)
    1      ERROR        an error of its own: an agent stopped on error, a recorder that cannot
                        write, a failed bench case or design condition (``check``)
    2      BAD_INPUT    bad input: a flag, scenario or credentials refused, nothing was started
    3      FAULT        a fault during the run (the message names the agent or the file)
           AGENT_FAULT  (the same 3) an agent process whose robot or plant failed mid-run
    4      INVALID      an invalid result: a realtime run late on more than ``--max-late`` of
                        its steps
    130    INTERRUPTED  Ctrl-C (128 + SIGINT)
    143    TERMINATED   SIGTERM (128 + SIGTERM)
    =====  ===========  ===================================================================
    """

    OK = 0
    ERROR = 1
    BAD_INPUT = 2
    FAULT = 3
    AGENT_FAULT = 3  # an alias of FAULT: what an agent process exits with on a robot or plant failure
    INVALID = 4
    INTERRUPTED = 130
    TERMINATED = 143
