"""The --mode / --modes options of shot, compare, bench, walk and accuracy (parsing only: no GL)."""

from __future__ import annotations

import pytest

from dirlight.cli import build_parser
from viewer.shading import MODES, VARIANTS


@pytest.mark.parametrize("command", [["shot", "s.toml", "--camera", "a", "--out", "x.png"],
                                     ["compare", "s.toml", "--camera", "a"], ["bench", "s.toml"], ["walk", "s.toml"]])
def test_mode_option(command, capsys):
    ap = build_parser()
    assert ap.parse_args(command).mode is None  # the scene's default: ad, or ad+sun with a sun layer
    for m in VARIANTS:
        assert ap.parse_args([*command, "--mode", m]).mode == m
    assert ap.parse_args([*command, "--sun-mask", "visibility"]).sun_mask == "visibility"
    with pytest.raises(SystemExit):
        ap.parse_args([*command, "--mode", "phong"])
    assert "invalid choice" in capsys.readouterr().err


def test_modes_lists(capsys):
    ap = build_parser()
    assert ap.parse_args(["bench", "s.toml", "--modes", "flat,sh,dominant,ad,ad-unfiltered,ad+probes"]).modes == list(MODES)
    assert ap.parse_args(["bench", "s.toml", "--modes", "ad, flat,ad"]).modes == ["ad", "flat"]
    assert ap.parse_args(["bench", "s.toml"]).modes is None
    assert ap.parse_args(["accuracy", "a.toml", "b.toml", "--modes", "flat,ad"]).modes == ["flat", "ad"]
    assert ap.parse_args(["bench", "s.toml", "--modes", "ad,ad+sun"]).modes == ["ad", "ad+sun"]
    for bad in ("flat,phong", ","):
        with pytest.raises(SystemExit):
            ap.parse_args(["bench", "s.toml", "--modes", bad])
        assert "modes must be" in capsys.readouterr().err
