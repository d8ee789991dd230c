"""oed.identify.consistent: the projections that stop without converging are told once per run."""

from __future__ import annotations

import logging

from oed.identify.consistent import projection_notes


def test_projections_that_did_not_converge_make_one_note_and_one_warning(caplog):
    assert projection_notes({}) == []
    with caplog.at_level(logging.WARNING, logger="oed"):
        notes = projection_notes({"before": ("Maximum_Iterations_Exceeded", -1.2),
                                  "after": ("Maximum_Iterations_Exceeded", 1.19)})
    assert len(notes) == 1 and "'before' and 'after'" in notes[0] and "Maximum_Iterations_Exceeded" in notes[0]
    assert [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING] == notes
