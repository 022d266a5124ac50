"""`supsafe bench online` runs end to end and reports its figures (shape only: timing figures are
measured by the bench itself, never asserted in tests)."""

import json
import subprocess
import sys

import pytest


def run_bench(tmp_path, *args):
    cmd = [sys.executable, "-m", "supsafe", "bench", "online", "--map", "lab17", "--profile", "paper", "--json", *args]
    env = {**__import__("os").environ, "SUPSAFE_CACHE_DIR": str(tmp_path / "kernels")}
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)


def test_the_bench_reports_the_required_figures_and_where_latency_arose(tmp_path):
    res = run_bench(tmp_path, "--seconds", "1.5", "--probe-seconds", "0.3", "--plain")
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    for key in ("tick_p50_ms", "tick_p99_ms", "updates_per_tick", "missed_deadlines"):
        assert isinstance(out[key], (int, float)), key
    assert out["ticks"] >= 10 and out["transitions_stored"] == out["transitions"]
    assert set(out["late_causes"]) == {"training_overrun", "late_wake", "before_tick", "tick_gc", "tick_cpu",
                                       "tick_wait"}
    assert sum(out["late_causes"].values()) == out["late_ticks"]
    assert out["late_ticks_cpu_within_deadline"] <= out["late_ticks"]
    assert out["missed_deadlines_late_start"] <= out["missed_deadlines"]
    assert out["tuning"]["gc"] == "auto" and out["tuning"]["priority"] is None  # --plain
    assert out["idle_loop_wakeups"] >= 10
    probe = out["spin_probe"]
    assert probe["seconds"] == 0.3 and len(probe["per_cpu"]) >= 1


@pytest.mark.parametrize("args, match", [
    (["--seconds", "0"], "seconds"),
    (["--probe-seconds", "-1"], "probe-seconds"),
    (["--spin-ms", "100"], "spin_s"),
    (["--priority", "120"], "priority"),
])
def test_bad_bench_options_are_refused(tmp_path, args, match):
    res = run_bench(tmp_path, *args)
    assert res.returncode != 0 and match in res.stderr
