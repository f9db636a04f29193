"""Session limits: the refusal budget's token bucket (DESIGN §2: a spec flood is rate-limited)."""

from __future__ import annotations

from uavmesh.link.limits import TokenBucket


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
