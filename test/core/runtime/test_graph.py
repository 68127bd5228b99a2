"""The closed-loop graph description and ``hierplan up``'s input checks (no processes)."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from hierplan.cli import main
from hierplan.runtime.errors import GraphError
from hierplan.runtime.graph import GraphConfig, free_port, scenario_graph


def params_of(argv: tuple[str, ...]) -> dict[str, str]:
    out = {}
    for flag, value in itertools.pairwise(argv):
        if flag == "-p":
            key, _, val = value.partition(":=")
            out[key] = val
    return out


def test_known_graph_order_groups_and_wiring(tmp_path: Path) -> None:
    specs = scenario_graph(GraphConfig(ice_port=12345), root=tmp_path)
    names = [s.name for s in specs]
    assert names == [
        "qwerk_emulator",
        "terk_bridge",
        "sim_camera",
        "localiser",
        "global_planner",
        "rhc_planner",
    ]
    groups = {s.name: s.stop_group for s in specs}
    assert groups["terk_bridge"] > max(groups[n] for n in names[2:])
    assert groups["qwerk_emulator"] > groups["terk_bridge"]
    by = {s.name: s for s in specs}
    assert by["rhc_planner"].argv[0] == str(
        tmp_path / "install/hierplan_mid/lib/hierplan_mid/rhc_planner"
    )
    assert "__node:=rhc_planner" in by["rhc_planner"].argv
    emu, bridge = params_of(by["qwerk_emulator"].argv), params_of(by["terk_bridge"].argv)
    assert emu["port"] == bridge["port"] == "12345"
    assert emu["host"] == bridge["host"] == "127.0.0.1"
    assert emu["world_file"] == "paper_known"
    gp = params_of(by["global_planner"].argv)
    assert gp["mode"] == "known"
    assert "world_file" not in gp  # the map comes from the camera
    assert gp["field_size"] == "[3.6576,2.4384]"
    # One owner of the margin: the bare robot and the margin, the planner adds them.
    assert float(gp["robot_radius"]) == pytest.approx(0.09)
    assert float(gp["safety_margin"]) == pytest.approx(0.02)
    assert "recovery_margin" not in gp
    # The follower's sets already hold the radius: it takes no radius of its own.
    assert "robot_radius" not in params_of(by["rhc_planner"].argv)
    # Real time: nobody is told to use /clock.
    assert all("use_sim_time" not in params_of(s.argv) for s in specs)


def test_time_scale_goes_to_the_emulator_and_sim_time_to_the_rest(tmp_path: Path) -> None:
    specs = scenario_graph(GraphConfig(time_scale=4.0), root=tmp_path)
    for s in specs:
        p = params_of(s.argv)
        if s.name == "qwerk_emulator":
            assert p["time_scale"] == "4.0"
            assert "use_sim_time" not in p
        else:
            assert p["use_sim_time"] == "true", s.name
    by = {s.name: params_of(s.argv) for s in specs}
    assert float(by["sim_camera"]["rate"]) == pytest.approx(7.5)  # 30 frames per wall second
    assert float(by["qwerk_emulator"]["rate"]) == pytest.approx(25.0)
    assert float(by["rhc_planner"]["command_rate"]) == pytest.approx(12.5)


def test_unknown_scenario_and_overrides(tmp_path: Path) -> None:
    specs = scenario_graph(
        GraphConfig(unknown=True, params={"rhc_planner": {"horizon": 2.5}}), root=tmp_path
    )
    by = {s.name: params_of(s.argv) for s in specs}
    assert by["global_planner"]["mode"] == "unknown"
    assert by["sim_camera"]["world_file"] == "paper_unknown"
    assert float(by["global_planner"]["robot_radius"]) == pytest.approx(0.09)
    assert float(by["global_planner"]["safety_margin"]) == pytest.approx(0.02)
    wide = scenario_graph(GraphConfig(unknown=True, safety_margin=0.03), root=tmp_path)
    gp = params_of(next(s for s in wide if s.name == "global_planner").argv)
    assert float(gp["safety_margin"]) == pytest.approx(0.03)
    assert float(by["global_planner"]["grid_resolution"]) == pytest.approx(2.5 / 50)
    assert by["global_planner"]["sensor_horizon"] == "10"
    assert by["rhc_planner"]["horizon"] == "2.5"
    # Grid waypoints: straight runs collapsed (half a cell), first target 4 cells ahead, and
    # a longer pose timeout (see graph.py); the known map keeps the node's defaults.
    assert float(by["rhc_planner"]["waypoint_tolerance"]) == pytest.approx(0.5 * 2.5 / 50)
    assert float(by["rhc_planner"]["waypoint_lookahead"]) == pytest.approx(4 * 2.5 / 50)
    assert float(by["rhc_planner"]["pose_timeout"]) == pytest.approx(1.0)
    known = {s.name: params_of(s.argv) for s in scenario_graph(GraphConfig(), root=tmp_path)}
    assert "waypoint_lookahead" not in known["rhc_planner"]
    assert "pose_timeout" not in known["rhc_planner"]


def test_world_path_is_made_absolute(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    src = Path(__file__).resolve().parents[3] / "src/hierplan/worlds/paper_known.yaml"
    (tmp_path / "w.yaml").write_text(src.read_text())
    monkeypatch.chdir(tmp_path)
    specs = scenario_graph(GraphConfig(world="w.yaml"), root=tmp_path)
    assert params_of(specs[0].argv)["world_file"] == str(tmp_path / "w.yaml")


def test_bad_inputs(tmp_path: Path) -> None:
    with pytest.raises(GraphError, match="time scale must be in"):
        scenario_graph(GraphConfig(time_scale=0.0))
    with pytest.raises(GraphError, match="time scale must be in"):
        scenario_graph(GraphConfig(time_scale=float("nan")))
    with pytest.raises(GraphError, match="safety margin"):
        scenario_graph(GraphConfig(safety_margin=-0.1))
    with pytest.raises(GraphError, match="unknown node"):
        scenario_graph(GraphConfig(params={"rviz": {}}))
    with pytest.raises(GraphError, match="invalid world"):
        scenario_graph(GraphConfig(world=str(tmp_path / "missing.yaml")))
    with pytest.raises(GraphError, match="no 'unknown' section"):
        scenario_graph(GraphConfig(world="paper_known", unknown=True))


def test_free_port_is_bindable() -> None:
    import socket

    port = free_port()
    with socket.socket() as s:
        s.bind(("127.0.0.1", port))


def test_up_reports_missing_executables(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("HIERPLAN_ROOT", str(tmp_path))  # an empty "checkout": nothing built
    assert main(["up"]) == 2
    err = capsys.readouterr().err
    assert "hierplan_mid/rhc_planner (node 'rhc_planner')" in err
    assert "hierplan_terk_bridge/qwerk_emulator" in err
    assert "make setup" in err


def test_up_rejects_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["up", "--time-scale", "-1"]) == 2
    assert "time scale" in capsys.readouterr().err
    assert main(["up", "paper_known", "--unknown"]) == 2
    assert "no 'unknown' section" in capsys.readouterr().err


def test_parse_params() -> None:
    from hierplan.cli.commands.up import parse_params

    assert parse_params(["rhc_planner.horizon=3.0", "qwerk_emulator.seed=4", "a.b=x"]) == {
        "rhc_planner": {"horizon": 3.0},
        "qwerk_emulator": {"seed": 4},
        "a": {"b": "x"},
    }
    for bad in ("horizon=3", "rhc_planner.horizon", ".x=1", "n.=1"):
        with pytest.raises(GraphError, match=r"expected NODE\.NAME=VALUE"):
            parse_params([bad])


def test_up_rejects_params_of_unknown_nodes(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["up", "-p", "rviz.x=1"]) == 2
    assert "unknown node(s): rviz" in capsys.readouterr().err


def test_every_node_loads_the_short_lease_dds_profile_unless_the_user_names_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import xml.etree.ElementTree as ET

    from hierplan.runtime.graph import DDS_ENV, DDS_PROFILE

    monkeypatch.delenv("FASTRTPS_DEFAULT_PROFILES_FILE", raising=False)
    specs = scenario_graph(GraphConfig(ice_port=12345), root=tmp_path)
    assert all(s.env == DDS_ENV for s in specs)
    assert DDS_ENV["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(DDS_PROFILE)
    assert DDS_ENV["RMW_FASTRTPS_USE_QOS_FROM_XML"] == "1"
    ns = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    part = ET.parse(DDS_PROFILE).getroot().find("f:participant", ns)
    assert part is not None
    assert part.get("is_default_profile") == "true"
    lease = part.find("f:rtps/f:builtin/f:discovery_config/f:leaseDuration/f:sec", ns)
    assert lease is not None
    assert lease.text == "5"
    for kind in ("data_reader", "data_writer"):
        memory = ET.parse(DDS_PROFILE).getroot().find(f"f:{kind}/f:historyMemoryPolicy", ns)
        assert memory is not None
        assert memory.text == "DYNAMIC"
    monkeypatch.setenv("FASTRTPS_DEFAULT_PROFILES_FILE", str(tmp_path / "mine.xml"))
    specs = scenario_graph(GraphConfig(ice_port=12345), root=tmp_path)
    assert all(not s.env for s in specs)


def test_the_safety_filter_sits_between_the_planner_and_the_bridge_when_turned_on(
    tmp_path: Path,
) -> None:
    on = GraphConfig(ice_port=12345, safety_filter=True)
    by = {s.name: s for s in scenario_graph(on, root=tmp_path)}
    assert by["safety_filter"].argv[0] == str(
        tmp_path / "install/hierplan_terk_bridge/lib/hierplan_terk_bridge/safety_filter"
    )
    sf = params_of(by["safety_filter"].argv)
    assert float(sf["robot_radius"]) == pytest.approx(0.09)  # the bare robot, not the margin
    assert sf["field_size"] == "[3.6576,2.4384]"
    assert "wheel_speeds:=wheel_speeds_safe" in by["terk_bridge"].argv
    assert by["safety_filter"].stop_group < by["terk_bridge"].stop_group
    off = {s.name: s for s in scenario_graph(GraphConfig(), root=tmp_path)}
    assert "safety_filter" not in off
    assert not any("wheel_speeds_safe" in a for a in off["terk_bridge"].argv)
    slow = scenario_graph(GraphConfig(time_scale=4.0, safety_filter=True), root=tmp_path)
    sf4 = params_of(next(s for s in slow if s.name == "safety_filter").argv)
    assert sf4["use_sim_time"] == "true"
    assert float(sf4["rate"]) == pytest.approx(12.5)
