"""stereopilot.sim.run against the command line's sim."""

from __future__ import annotations

import json

import pytest

from stereopilot import sim


@pytest.mark.parametrize("policy", ["default", "seed", "oracle"])
def test_a_run_is_the_clis_row(cli, tmp_path, policy):
    out = tmp_path / "s.json"
    cli("sim", "--world", "room", "--seconds", "4", "--policy", policy, "--threads", "1",
        "--json", out)
    j = json.loads(out.read_text())
    row = sim.run("room", 4, policy)
    for k in ("world", "policy", "collisions", "distance_m", "min_clearance_m", "frames",
              "seconds", "path_digest"):
        assert getattr(row, k) == j[k], k
    assert list(row.collision_times_s) == j["collision_times_s"]
    assert row.frames > 0
    assert (row.match_ms == 0) == (policy == "oracle")


def test_bad_settings_raise_value_error(cli):
    for kw, flags in ((dict(seconds=0), ["--seconds", "0"]), (dict(fps=2), ["--fps", "2"])):
        with pytest.raises(ValueError) as e:
            sim.run("room", **{"seconds": 1, **kw})
        r = cli("sim", "--world", "room", *(["--seconds", "1"] if "seconds" not in kw else []),
                *flags, check=False)
        assert str(e.value) in r.stderr
    with pytest.raises(ValueError, match="bundled"):
        sim.run("no-such-world", 1)
    with pytest.raises(ValueError, match="policy"):
        sim.run("room", 1, "fastest")
    with pytest.raises(ValueError):
        sim.run("room", 1, preset="turbo")
