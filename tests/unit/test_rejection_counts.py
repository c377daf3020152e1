"""The run's summary says what was rejected or malformed, honestly (issue 16: a faulted run printed
"rejected messages: none" while its recording counted 36,487 malformed samples)."""

from __future__ import annotations

from orchestrator.results.rejections import format_table


def test_none_only_when_nothing_was_rejected_or_malformed() -> None:
    assert format_table({}, 0, {1: 0, 2: 0}) == "rejected messages: none"


def test_malformed_samples_are_counted_even_without_rejection_events() -> None:
    assert format_table({}, 36487, {1: 0, 2: 12}).splitlines() == [
        "rejected messages: none reported by key (a faulted run's agents may not have reported theirs)",
        "malformed samples in the recording: 36,487",
        "malformed or foreign samples the agents dropped: agent 2: 12",
    ]


def test_rejections_by_key_come_first() -> None:
    lines = format_table({(2, "swarm/r/state/3", "source"): 5}, 7).splitlines()
    assert lines[0] == "rejected messages (dropped by the agents' own checks):"
    assert lines[2].split() == ["2", "swarm/r/state/3", "source", "5"]
    assert lines[-1] == "malformed samples in the recording: 7"
