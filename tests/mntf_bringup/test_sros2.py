"""The example SROS2 policy: well-formed, and only the right enclaves hold the sensitive rights."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from mntf_bringup.sros2 import policy_xml


def _rights(kind: str, mode: str, name: str) -> set[str]:
    root = ET.fromstring(policy_xml())
    out = set()
    for enclave in root.iter("enclave"):
        for group in enclave.iter(kind):
            if group.get(mode) == "ALLOW" and any(e.text == name for e in group):
                out.add(enclave.get("path", ""))
    return out


def test_only_the_planner_serves_and_only_the_cli_calls_load_and_save_map() -> None:
    assert _rights("services", "reply", "save_map") == {"/mntf/planner"}
    # map_publisher's is nav_msgs/LoadMap at /load_map; the planner's is /mntf/load_map.
    assert _rights("services", "reply", "load_map") == {"/mntf/planner", "/map_publisher"}
    for service in ("load_map", "save_map"):
        assert _rights("services", "request", service) == {"/mntf/mntf_cli"}


def test_only_the_trainer_publishes_subnetwork_status() -> None:
    assert _rights("topics", "publish", "subnetwork_status") == {"/mntf/trainer"}
    assert "/mntf/planner" in _rights("topics", "subscribe", "subnetwork_status")


def test_every_stack_node_may_publish_diagnostics() -> None:
    root = ET.fromstring(policy_xml())
    assert _rights("topics", "publish", "/diagnostics") == {e.get("path", "") for e in root.iter("enclave")}


def test_every_stack_node_has_an_enclave() -> None:
    from pathlib import Path

    from mntf_bringup.core.stack import load_stack

    stack = load_stack(Path(__file__).resolve().parents[2] / "mntf_bringup" / "config" / "stack.yaml")
    root = ET.fromstring(policy_xml())
    nodes = {p.get("node") for p in root.iter("profile")}
    assert set(stack.nodes) - {"recorder", "player"} <= nodes


def test_the_policy_in_docs_is_the_generated_one() -> None:
    from pathlib import Path

    doc = Path(__file__).resolve().parents[2] / "docs" / "sros2_policy.xml"
    assert doc.read_text() == policy_xml(), "regenerate: python -m mntf_bringup.sros2 > docs/sros2_policy.xml"


def test_only_the_trainer_serves_weights_and_only_the_planner_fetches_them() -> None:
    assert _rights("services", "reply", "get_weights") == {"/mntf/trainer"}
    assert _rights("services", "request", "get_weights") == {"/mntf/planner"}
