"""Refused type names (DESIGN §2: every table is bounded and evicts the idlest): a remembered
name costs no new lookup, the least recently refused is forgotten, suggestions are rate-limited."""

from __future__ import annotations

import logging
from typing import Any

import pytest

from uavmesh.codec import Layout, compile_layout
from uavmesh.link.refusals import SUGGESTION_INTERVAL_S, TypeResolver


def counting(resolver: TypeResolver, monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The names ``resolver`` looks up in the typestore (its remembered refusals cost none)."""
    looked_up: list[str] = []
    compile_ = resolver._compile

    def spy(type_name: str, now: float) -> Any:
        looked_up.append(type_name)
        return compile_(type_name, now)

    monkeypatch.setattr(resolver, "_compile", spy)
    return looked_up


def test_a_refused_name_is_remembered_least_recently_refused_evicted(
    typestore: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    resolver = TypeResolver(typestore, 256, 0, max_refused=2)
    looked_up = counting(resolver, monkeypatch)
    for name in ("a_msgs/msg/A", "b_msgs/msg/B", "a_msgs/msg/A", "c_msgs/msg/C"):
        assert resolver.layout(name, 0.0) == f"unknown type {name}"
    assert looked_up == ["a_msgs/msg/A", "b_msgs/msg/B", "c_msgs/msg/C"]
    assert resolver.evicted == 1
    resolver.layout("a_msgs/msg/A", 0.0)  # refused again last: kept, B was the idlest
    resolver.layout("b_msgs/msg/B", 0.0)
    assert looked_up[3:] == ["b_msgs/msg/B"]


def test_suggestions_are_logged_at_most_once_per_interval(
    typestore: Any, caplog: pytest.LogCaptureFixture
) -> None:
    resolver = TypeResolver(typestore, 256, 0, max_refused=16)
    with caplog.at_level(logging.WARNING, logger="uavmesh.link.refusals"):
        resolver.layout("environ_msgs/msg/Ptj", 0.0)
        resolver.layout("environ_msgs/msg/Pti", SUGGESTION_INTERVAL_S / 2)  # too soon
        resolver.layout("environ_msgs/msg/Ptk", SUGGESTION_INTERVAL_S)  # one interval later
    assert caplog.text.count("did you mean") == 2
    assert "Pti" not in caplog.text


def test_a_known_type_is_compiled_once(typestore: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    resolver = TypeResolver(typestore, 256, 0, max_refused=2)
    looked_up = counting(resolver, monkeypatch)
    first = resolver.layout("environ_msgs/msg/Pth", 0.0)
    assert isinstance(first, Layout)
    assert resolver.layout("environ_msgs/msg/Pth", 1.0) is first
    assert looked_up == ["environ_msgs/msg/Pth"]


def test_layouts_leave_room_for_the_signature_trailer(typestore: Any) -> None:
    imu = "sensor_msgs/msg/Imu"  # truncated to fit: the trailer's 8 bytes cut it shorter
    layout = TypeResolver(typestore, 256, 8, max_refused=2).layout(imu, 0.0)
    assert isinstance(layout, Layout)
    assert layout.digest == compile_layout(typestore, imu, 256, 8).digest
    assert layout.size == compile_layout(typestore, imu, 256, 8).size < compile_layout(
        typestore, imu, 256, 0).size
