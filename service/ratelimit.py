"""A token bucket with injected time (pure): ``take(t_s)`` spends one token if there is one.

Used by the track table (new identities per source) and the Zenoh tracks_in gate."""

from __future__ import annotations

__all__ = ["TokenBucket"]


class TokenBucket:
    """``rate_hz`` tokens per second, at most ``burst`` (time injected, seconds)."""

    __slots__ = ("rate", "burst", "tokens", "t")

    def __init__(self, rate_hz: float, burst: float) -> None:
        self.rate, self.burst = float(rate_hz), float(burst)
        self.tokens, self.t = float(burst), None

    def take(self, t_s: float) -> bool:
        if self.t is not None and t_s > self.t:
            self.tokens = min(self.burst, self.tokens + (t_s - self.t) * self.rate)
        if self.t is None or t_s > self.t:
            self.t = t_s
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False
