"""Which benchmark cases ``bench --only`` picks: every label containing the text; none is an error."""

from __future__ import annotations

import pytest

from orchestrator.measure.bench import default_cases, select_cases


def _labels(texts: list[str]) -> list[str]:
    cases = default_cases(1.0, 1.0, 10, ["tcpss"], 100)
    return [c.label for c in select_cases(cases, texts)]


def test_a_text_picks_every_case_whose_label_contains_it() -> None:
    assert _labels(["paper realtime"]) == ["paper realtime"]
    picked = _labels(["paper"])
    assert len(picked) > 1 and all(label.startswith("paper") for label in picked)
    assert _labels(["ring-100", "radio"]) == ["ring-100", "ring-100 realtime", "radio-8"]


def test_a_text_in_no_label_is_an_error_naming_the_labels() -> None:
    with pytest.raises(ValueError, match="'nope' is in no case's label: paper, paper helics"):
        _labels(["nope"])
