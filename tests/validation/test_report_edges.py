"""Every section of the validation report at the smallest and the largest sizes of the full
report (``validation.report.EDGES``): each study runs to the end, and each claim it measures
holds."""

from __future__ import annotations

import pytest

from validation import report

#: Claims measured at the edges but held only by the full report, each with its reason.
FULL_ONLY = {
    "13.2": "PyElastica's settled tip at 100 elements needs the full report's settling time",
    "13.3": "PyElastica's settled tip at 100 elements needs the full report's settling time",
    "15.6": "a timing on shared cores",
}


def test_edges_cover_the_full_report():
    """Every section has edges, and each edge tuple holds the full report's extremes."""
    import inspect

    assert set(report.EDGES) == {s.key for s in report.SECTIONS}
    for section in report.SECTIONS:
        defaults = {k: v.default for k, v in inspect.signature(section.run).parameters.items()}
        full = defaults | report.FULL[section.key]
        for name, value in report.EDGES[section.key].items():
            default = full[name]
            if isinstance(default, tuple) and default and isinstance(default[0], int | float):
                assert min(value) == min(default) and max(value) == max(default), (
                    section.key,
                    name,
                )


@pytest.mark.slow
@pytest.mark.parametrize("key", [s.key for s in report.SECTIONS])
def test_section_at_its_edges(key):
    section = next(s for s in report.SECTIONS if s.key == key)
    report.TALLY.reset()  # each section alone: no counts of the tests before it
    with report.TALLY.section(key):
        result = section.run(**report.EDGES[key])
    refused = report.TALLY.refusals
    report.TALLY.reset()
    if key != "monitor":  # the monitor's own refusals are what its claims judge
        assert not refused, refused  # the monitor lets every other run through
    failed = []
    for i, claim in enumerate(section.claims, start=1):
        number = f"{section.number}.{i}"
        value, verdict = claim.evaluate(result)
        if number in FULL_ONLY:
            assert value is not None and value == value, (number, value)  # measured, not NaN
        elif verdict == "FAIL":
            failed.append(f"{number} {claim.text}: {value}")
    assert not failed, failed
    assert result.to_markdown()
