"""Which type names the ground cannot use, cheaply, however many unknown names arrive.

On the radio path an unknown type name costs one dictionary lookup: :class:`TypeResolver`
never computes "did you mean" suggestions for a spec. The reason for each refused name is
remembered in a bounded cache (the least recently refused name is evicted, counted), and the
operator's log gets the suggestions once per name, at most once per
``SUGGESTION_INTERVAL_S`` (a flood of fresh names cannot make the ground search the typestore
for each).
"""

from __future__ import annotations

import logging
from collections import OrderedDict
from typing import TYPE_CHECKING

from uavmesh.codec import Layout, compile_layout
from uavmesh.errors import UavmeshError
from uavmesh.msgs import UnknownTypeError, normalize_type_name, resolve_type

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

log = logging.getLogger(__name__)

SUGGESTION_INTERVAL_S = 1.0
"""Least time between two typestore searches for suggestions (operator's log only)."""


class TypeResolver:
    """Compiled layouts of the known types, and the bounded memory of refused names."""

    def __init__(self, typestore: Typestore, max_payload: int, trailer: int,
                 max_refused: int) -> None:
        self._typestore = typestore
        self.max_payload = max_payload
        self.trailer = trailer
        self.max_refused = max_refused
        self._layouts: dict[str, Layout] = {}  # at most one per type of the typestore
        self._refused: OrderedDict[str, str] = OrderedDict()
        self._suggested_at = float("-inf")
        self.evicted = 0

    def layout(self, type_name: str, now: float) -> Layout | str:
        """The ground's layout of ``type_name``, else why it has none (no suggestions)."""
        found = self._layouts.get(type_name)
        if found is not None:
            return found
        why = self._refused.get(type_name)
        if why is not None:
            self._refused.move_to_end(type_name)
            return why
        result = self._compile(type_name, now)
        if isinstance(result, Layout):
            self._layouts[type_name] = result
        else:
            self._remember(type_name, result)
        return result

    def _compile(self, type_name: str, now: float) -> Layout | str:
        full = normalize_type_name(type_name)
        if full not in self._typestore.fielddefs:
            self._log_suggestions(type_name, now)
            return f"unknown type {type_name}"
        try:
            return compile_layout(self._typestore, full, self.max_payload, self.trailer)
        except (UavmeshError, KeyError, ValueError) as exc:
            return f"cannot compile {type_name}: {exc}"

    def _remember(self, type_name: str, why: str) -> None:
        if len(self._refused) >= self.max_refused:
            self._refused.popitem(last=False)
            self.evicted += 1
        self._refused[type_name] = why

    def _log_suggestions(self, type_name: str, now: float) -> None:
        if now - self._suggested_at < SUGGESTION_INTERVAL_S:
            return
        self._suggested_at = now
        try:
            resolve_type(self._typestore, type_name)
        except UnknownTypeError as exc:
            if exc.suggestions:
                log.warning("a received spec names an %s", exc)
