"""Names: hostnames and topics (docs/wire-format.md) and their ROS 2 / DDS spellings."""

from __future__ import annotations

import re

from uavmesh.uav.errors import TopicNameError

NAME_RE = re.compile(r"^[A-Za-z0-9_./-]{1,64}$")
"""Hostnames and topics on the wire: no commas, at most 64 characters."""

DDS_TOPIC_PREFIX = "rt/"
"""ROS 2 maps topic ``/pth`` to the DDS topic ``rt/pth``."""


def check_name(name: str, what: str = "topic") -> str:
    """``name`` unchanged when it is a valid wire name, else :class:`TopicNameError`."""
    if not isinstance(name, str) or not NAME_RE.match(name):
        raise TopicNameError(
            f"{what} {name!r} is not 1-64 characters of letters, digits, '_', '.', '/', '-'"
        )
    return name


def check_topic(topic: str) -> str:
    """A wire topic: ``pth`` or ``sensors/pth`` (a leading ``/`` is removed)."""
    return check_name(topic.lstrip("/") if isinstance(topic, str) else topic, "topic")


def ros_topic(topic: str) -> str:
    """The ROS 2 topic name (``/pth``) of a wire topic (``pth``): used in the flight log."""
    return "/" + topic.lstrip("/")


def dds_topic(topic: str) -> str:
    """The DDS topic name (``rt/pth``) of a wire topic."""
    return DDS_TOPIC_PREFIX + topic.lstrip("/")


def topic_from_dds(dds_name: str) -> str | None:
    """The wire topic of a DDS topic name, or None when it is not a ROS 2 topic."""
    if not dds_name.startswith(DDS_TOPIC_PREFIX):
        return None
    topic = dds_name[len(DDS_TOPIC_PREFIX) :]
    return topic if NAME_RE.match(topic) else None


def dds_type_name(type_name: str) -> str:
    """``environ_msgs/msg/Pth`` -> ``environ_msgs::msg::dds_::Pth_`` (ROS 2 naming)."""
    parts = type_name.split("/")
    *scopes, leaf = parts
    return "::".join([*scopes, "dds_", leaf + "_"])


def type_from_dds(dds_name: str) -> str | None:
    """``environ_msgs::msg::dds_::Pth_`` -> ``environ_msgs/msg/Pth``; None for other names."""
    parts = dds_name.split("::")
    if len(parts) < 3 or parts[-2] != "dds_" or not parts[-1].endswith("_"):
        return None
    return "/".join([*parts[:-2], parts[-1][:-1]])
