"""The command entry points: one module per ``python -m orchestrator <command>`` (``add_arguments``, ``main``)."""
