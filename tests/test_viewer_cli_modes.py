"""The --mode / --modes options of shot, compare, bench, walk and accuracy (parsing only: no GL)."""

from __future__ import annotations

import pytest

from dirlight.cli import build_parser
from viewer.shading import DEFAULT_MODE, MODES


@pytest.mark.parametrize("command", [["shot", "s.toml", "--camera", "a", "--out", "x.png"],
                                     ["compare", "s.toml", "--camera", "a"], ["bench", "s.toml"], ["walk", "s.toml"]])
def test_mode_option(command, capsys):
    ap = build_parser()
    assert ap.parse_args(command).mode == DEFAULT_MODE == "ad"
    for m in MODES:
        assert ap.parse_args([*command, "--mode", m]).mode == m
    with pytest.raises(SystemExit):
        ap.parse_args([*command, "--mode", "phong"])
    assert "invalid choice" in capsys.readouterr().err


def test_modes_lists(capsys):
    ap = build_parser()
    assert ap.parse_args(["bench", "s.toml", "--modes", "flat,sh,dominant,ad,ad-unfiltered"]).modes == list(MODES)
    assert ap.parse_args(["bench", "s.toml", "--modes", "ad, flat,ad"]).modes == ["ad", "flat"]
    assert ap.parse_args(["bench", "s.toml"]).modes is None
    assert ap.parse_args(["accuracy", "a.toml", "b.toml", "--modes", "flat,ad"]).modes == ["flat", "ad"]
    for bad in ("flat,phong", ","):
        with pytest.raises(SystemExit):
            ap.parse_args(["bench", "s.toml", "--modes", bad])
        assert "modes must be" in capsys.readouterr().err
