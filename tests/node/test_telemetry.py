"""MCAP telemetry of a run and `insactor log summary`."""

import json
import time


from insactor.cli import main
from insactor.node import telemetry as telemetry_module
from insactor.node.log_summary import summarize_log
from insactor.node.telemetry import McapTelemetry


def test_every_tick_plan_and_instruction_of_a_run_is_in_the_log(make_node, tmp_path):
    log = McapTelemetry(tmp_path / "run.mcap")
    node, _ = make_node(telemetry=log, ddim_steps=2)
    stats = node.run(1.0)
    log.close()
    s = summarize_log(tmp_path / "run.mcap")
    assert s.complete
    assert (s.ticks, s.first_tick, s.last_tick, s.missing_ticks) == (30, 0, 29, 0)
    assert s.plans["requested"] == stats.replans
    assert s.plans["installed"] == stats.plans_installed
    assert s.modes["hold"] == stats.hold_ticks
    assert s.instructions == [{"t_s": 0.0, "text": "a person walks forward", "waypoints_xy": []}]


def test_a_file_whose_run_was_killed_is_read_up_to_its_last_flush(tmp_path, monkeypatch):
    monkeypatch.setattr(telemetry_module, "FLUSH_INTERVAL_S", 0.05)
    log = McapTelemetry(tmp_path / "killed.mcap")
    log.write("fault", {"t_s": 0.0, "kind": "fall", "message": "one"})
    time.sleep(0.06)
    log.write("fault", {"t_s": 0.1, "kind": "fall", "message": "two"})
    log.write("fault", {"t_s": 0.2, "kind": "fall", "message": "three (not flushed)"})
    s = summarize_log(tmp_path / "killed.mcap")
    assert not s.complete
    assert s.faults == {"fall": 2}


def test_log_summary_prints_json_and_rejects_a_file_that_is_not_mcap(tmp_path, capsys):
    log = McapTelemetry(tmp_path / "a.mcap")
    log.write("instruction", {"t_s": 0.0, "text": "walk", "waypoints_xy": [[1.0, 2.0]]})
    log.close()
    assert main(["log", "summary", str(tmp_path / "a.mcap"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["instructions"][0]["waypoints_xy"] == [[1.0, 2.0]]
    (tmp_path / "b.mcap").write_text("hello")
    assert main(["log", "summary", str(tmp_path / "b.mcap")]) == 2
    assert capsys.readouterr().err.strip() == f"insactor: error: {tmp_path / 'b.mcap'}: not an MCAP file (bad magic)"
