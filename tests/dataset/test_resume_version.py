"""A sweep is only resumed by the ehadata version that wrote its shards."""

from pathlib import Path

import pytest

import ehadata
from ehadata.campaign import load_campaign
from ehadata.dataset.generate import MANIFEST, generate, parts_path
from ehadata.errors import ConfigError


def test_resume_refuses_shards_of_another_version(tmp_path):
    campaign = load_campaign(Path(__file__).parents[2] / "generators" / "quickstart.toml")
    out = tmp_path / "q.h5"
    parts = parts_path(out)
    parts.mkdir()
    (parts / MANIFEST).write_text("# written by ehadata 0.0.1\n" + campaign.text, encoding="utf-8")
    with pytest.raises(ConfigError, match=r"written by ehadata 0\.0\.1, this is ehadata " + ehadata.__version__):
        generate(campaign, out, resume=True)
    assert not out.exists()
