"""Tests of the flexrobust command (thin front end over the studies)."""

import pytest

from flexrobust import cli


def test_lists_every_study(capsys):
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("flexible_link_gpi", "passivity_ecp"):
        assert name in out
    assert cli.study_names() == sorted(cli.study_names())


def test_unknown_study_is_rejected(capsys):
    with pytest.raises(SystemExit):
        cli.main(["study", "no_such_study"])
    assert "invalid choice" in capsys.readouterr().err
