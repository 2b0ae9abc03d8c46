"""Presets, config files and their validation messages."""

from __future__ import annotations

import pytest

from progressive import settings as S


def test_every_shipped_preset_loads():
    names = S.preset_names()
    assert {"draft", "preview", "final", "paper"} <= set(names)
    for name in names:
        s = S.resolve(preset=name)
        assert s.preset == name
        assert s.threshold > 0


def test_presets_document_every_key_inline():
    keys = {f for f in S._FIELDS if f != "preset"}
    for path in (p for p in S.PRESET_DIR.iterdir() if p.name.endswith(".toml")):
        lines = [l for l in path.read_text().splitlines() if "=" in l and not l.startswith("#")]
        documented = {l.split("=")[0].strip() for l in lines if "#" in l.split("=", 1)[1]}
        assert documented == keys, path.name


def test_paper_preset_is_the_papers_viewing():
    s = S.resolve(preset="paper")
    assert s.model == "model3" and s.fov_deg == 35.0 and s.viewing == "life-size"
    assert s.csf == "daly_paper"


def test_presets_get_stricter():
    # The presets' unit is a JOD, higher is better: a stricter preset asks for more.
    t = [S.resolve(preset=n).threshold for n in ("draft", "preview", "final")]
    assert t[0] < t[1] < t[2]


def test_preset_name_is_case_insensitive():
    assert S.resolve(preset="PREVIEW").preset == "preview"


def test_overrides_beat_the_preset_and_config(tmp_path):
    cfg = tmp_path / "mine.toml"
    cfg.write_text("threshold = 0.07\nmax_spp = 64\n")
    s = S.resolve(preset=None, config=cfg, max_spp=32)
    assert s.threshold == 0.07 and s.max_spp == 32
    assert s.preset == "mine.toml"
    layered = S.resolve(preset="final", config=cfg)
    assert layered.threshold == 0.07 and layered.min_spp == S.resolve(preset="final").min_spp


def test_unknown_preset_lists_valid_and_closest():
    with pytest.raises(
        ValueError, match=r"unknown preset 'previw'; did you mean 'preview'\?.*draft"
    ):
        S.resolve(preset="previw")


def test_unknown_key_names_the_closest(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("treshold = 0.1\n")
    with pytest.raises(
        ValueError, match=r"bad.toml: unknown key 'treshold'; did you mean 'threshold'"
    ):
        S.resolve(preset=None, config=cfg)


def test_wrong_type_in_config(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text('max_spp = "lots"\n')
    with pytest.raises(ValueError, match=r"'max_spp' must be int, got 'lots'"):
        S.resolve(preset=None, config=cfg)


def test_invalid_toml(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("threshold = = 1\n")
    with pytest.raises(ValueError, match="is not valid TOML"):
        S.resolve(preset=None, config=cfg)


def test_missing_config_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="config file not found"):
        S.resolve(preset=None, config=tmp_path / "nope.toml")


@pytest.mark.parametrize("threshold", [0.0, -0.1])
def test_threshold_must_be_positive(threshold):
    with pytest.raises(ValueError, match="threshold must be positive"):
        S.resolve(threshold=threshold)


def test_min_spp_above_max_spp():
    with pytest.raises(ValueError, match=r"min_spp \(64\) is larger than max_spp \(8\)"):
        S.resolve(min_spp=64, max_spp=8)


def test_unknown_model_and_non_driving_model():
    with pytest.raises(ValueError, match=r"unknown model 'modle3'; did you mean 'model3'"):
        S.resolve(model="modle3")
    with pytest.raises(ValueError, match="model 'model2' cannot drive the stop"):
        S.resolve(model="model2")


def test_out_of_range_values():
    with pytest.raises(ValueError, match="time_limit_s must be 0"):
        S.resolve(time_limit_s=-1.0)
    with pytest.raises(ValueError, match="unknown schedule 'doubel'; did you mean 'doubling'"):
        S.resolve(schedule="doubel")
    with pytest.raises(ValueError, match="fov_deg must be 0"):
        S.resolve(fov_deg=400.0)
    with pytest.raises(ValueError, match="unknown CSF"):
        S.resolve(csf="nope")


def test_sampling_hash_ignores_the_stop_but_not_the_sampling():
    base = S.resolve()
    assert base.sampling_hash() == base.replace(threshold=0.01, max_spp=99999).sampling_hash()
    assert base.sampling_hash() != base.replace(initial_spp=8).sampling_hash()
    assert base.sampling_hash() != base.replace(model="model1").sampling_hash()
