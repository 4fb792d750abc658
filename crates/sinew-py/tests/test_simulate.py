"""sinew.simulate against `sinew simulate --json` (the CLI binary)."""

import json

import pytest

import sinew
from conftest import run_cli


@pytest.mark.parametrize("skin", ["lbs", "dqs", "none"])
def test_simulate_state_hash_equals_cli(fox, fox_path, cli, skin):
    args = dict(count=6, seconds=0.5, hz=60.0, skin=skin, threads=2)
    out = run_cli(
        cli, "simulate", "--model", str(fox_path), "--count", "6", "--seconds", "0.5",
        "--hz", "60", "--skin", skin, "--threads", "2", "--json",
    )
    ref = json.loads(out.stdout.strip().splitlines()[-1])
    r = sinew.simulate(fox, **args)
    assert set(r) == set(ref)
    for k in ("model", "count", "joints_per_character", "vertices_per_character", "frames", "hz", "skin"):
        assert r[k] == ref[k], k
    assert set(r["stages"]) == set(ref["stages"])
    assert r["frames"] == 30
    assert r["state_hash"] == ref["state_hash"]
    assert len(r["state_hash"]) == 16
    assert r["frame_ms"]["p50"] <= r["frame_ms"]["p95"]


def test_simulate_is_deterministic_and_state_dependent(fox):
    a = sinew.simulate(fox, count=4, seconds=0.25, skin="none", threads=2)
    b = sinew.simulate(fox, count=4, seconds=0.25, skin="none", threads=2)
    c = sinew.simulate(fox, count=4, seconds=0.5, skin="none", threads=2)
    assert a["state_hash"] == b["state_hash"] != c["state_hash"]


def test_simulate_bad_input(fox):
    with pytest.raises(ValueError, match="count must be at least 1"):
        sinew.simulate(fox, count=0)
    with pytest.raises(ValueError, match="seconds must be positive"):
        sinew.simulate(fox, count=1, seconds=float("nan"))
    with pytest.raises(ValueError, match="hz must be positive"):
        sinew.simulate(fox, count=1, hz=-1)
    with pytest.raises(ValueError, match="skin must be one of"):
        sinew.simulate(fox, count=1, skin="gpu")
    with pytest.raises(ValueError, match="threads must be at least 1"):
        sinew.simulate(fox, count=1, threads=0)
