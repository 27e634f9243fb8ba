"""The --mode / --modes options of shot, compare, bench, walk and accuracy (parsing only: no GL)."""

from __future__ import annotations

import pytest

from baker.variant import Variant
from dirlight.cli import build_parser

MODES = ("flat", "sh", "dominant", "ad", "ad-unfiltered", "ad+probes")  # each base, and ad with the probes


def _variants(*names: str) -> tuple[Variant, ...]:
    return tuple(Variant.parse(n) for n in names)


@pytest.mark.parametrize("command", [["shot", "s.toml", "--camera", "a", "--out", "x.png"],
                                     ["compare", "s.toml", "--camera", "a"], ["bench", "s.toml"], ["walk", "s.toml"]])
def test_mode_option(command, capsys):
    ap = build_parser()
    assert ap.parse_args(command).mode is None  # the scene's default: ad, or ad+sun with a sun layer
    for m in Variant.all():  # every mode, with and without the sun layer
        assert ap.parse_args([*command, "--mode", str(m)]).mode == m
    assert ap.parse_args([*command, "--sun-mask", "visibility"]).sun_mask == "visibility"
    with pytest.raises(SystemExit):
        ap.parse_args([*command, "--mode", "phong"])
    assert "unknown shading variant 'phong'" in capsys.readouterr().err


def test_modes_lists(capsys):
    ap = build_parser()
    assert ap.parse_args(["bench", "s.toml", "--modes", "flat,sh,dominant,ad,ad-unfiltered,ad+probes"]).modes == _variants(*MODES)
    assert ap.parse_args(["bench", "s.toml", "--modes", "ad, flat,ad"]).modes == _variants("ad", "flat")
    assert ap.parse_args(["bench", "s.toml"]).modes is None
    assert ap.parse_args(["accuracy", "a.toml", "b.toml", "--modes", "flat,ad"]).modes == _variants("flat", "ad")
    assert ap.parse_args(["bench", "s.toml", "--modes", "ad,ad+sun"]).modes == _variants("ad", "ad+sun")
    for bad, why in (("flat,phong", "unknown shading variant 'phong'"),
                     (",", "expected a comma-separated list of shading variants")):
        with pytest.raises(SystemExit):
            ap.parse_args(["bench", "s.toml", "--modes", bad])
        assert why in capsys.readouterr().err
