"""Session limits: the refusal budget's token bucket (DESIGN §2: a spec flood is rate-limited)."""

from __future__ import annotations

import pytest

from uavmesh.link.errors import SessionError
from uavmesh.link.limits import SessionLimits, TokenBucket


def test_a_bucket_of_one_gives_its_last_token() -> None:
    bucket = TokenBucket(rate=1.0, burst=1, now=0.0)
    assert bucket.take(0.0)  # exactly one token left: spent
    assert not bucket.take(0.0)


def test_tokens_refill_at_rate_per_second_up_to_burst() -> None:
    bucket = TokenBucket(rate=4.0, burst=2, now=0.0)
    assert [bucket.take(0.0) for _ in range(3)] == [True, True, False]
    assert bucket.take(0.25)  # 0.25 s at 4 per second: one token
    assert not bucket.take(0.25)
    assert [bucket.take(100.0) for _ in range(3)] == [True, True, False]  # capped at burst


@pytest.mark.parametrize("name", ["max_sources", "max_codes", "duplicate_memory",
                                  "max_refused_names", "max_reply_memory", "refusal_burst"])
def test_every_count_limit_must_be_at_least_one(name: str) -> None:
    SessionLimits(**{name: 1})  # the smallest allowed
    with pytest.raises(SessionError, match=r"^session limits must be at least 1$"):
        SessionLimits(**{name: 0})


@pytest.mark.parametrize(("changes", "ok"), [
    ({"unregistered_ttl": 0.0}, False), ({"unregistered_ttl": 1e-9}, True),
    ({"unregistered_ttl": float("nan")}, False),
    ({"refusal_rate": -1e-9}, False), ({"refusal_rate": 0.0}, True),
])
def test_the_ttl_is_positive_and_the_refusal_rate_not_negative(changes: dict[str, float],
                                                               ok: bool) -> None:
    if ok:
        SessionLimits(**changes)
        return
    with pytest.raises(SessionError, match=r"^unregistered_ttl must be > 0 and refusal_rate >= 0$"):
        SessionLimits(**changes)


@pytest.mark.parametrize("name", ["max_age", "max_ahead"])
@pytest.mark.parametrize(("value", "ok"), [(None, True), (0.0, True), (-1e-9, False),
                                           (float("nan"), False)])
def test_age_bounds_are_none_or_not_negative(name: str, value: float | None, ok: bool) -> None:
    if ok:
        SessionLimits(**{name: value})
        return
    with pytest.raises(SessionError, match=r"^max_age and max_ahead must be >= 0 \(or None\)$"):
        SessionLimits(**{name: value})
