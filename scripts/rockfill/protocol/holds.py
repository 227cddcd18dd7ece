"""Hold stages in lab time (effect E2): lab time advances in log-spaced increments, each followed
by mechanical re-equilibration, so delayed breaks redistribute load before the next increment."""
import math


def log_times(start, duration, first, per_decade=4):
    """Lab times t_k in (start, start + duration], log-spaced from start + first."""
    if not (duration > 0 and first > 0 and first <= duration):
        raise ValueError(f"hold: duration = {duration!r}, first increment = {first!r}: need 0 < first <= duration")
    if per_decade < 1:
        raise ValueError(f"hold: per_decade = {per_decade!r}: must be >= 1")
    n = max(1, math.ceil(per_decade * math.log10(duration / first)))
    ratio = (duration / first) ** (1.0 / n) if n > 0 else 1.0
    return [start + first * ratio ** k for k in range(n + 1)]


def hold(S, duration, first=1.0, per_decade=4, equilibrate=None, on_step=None, start=None, advance=None):
    """Advance S.labTime by `duration` s in log-spaced increments (first one `first` s,
    `per_decade` per decade); after each, call equilibrate(S) (default: 5000 steps) and
    on_step(S) if given. Returns the number of bonds broken by delay during the hold.
    start: the hold's starting lab time (default S.labTime); advance(dt): what advances the lab
    time (default S.advanceLabTime): a run resumed mid-hold passes both (checkpoint.py)."""
    equilibrate = equilibrate or (lambda s: s.run(5000))
    advance = advance or S.advanceLabTime
    broken = 0
    for t in log_times(S.labTime if start is None else start, duration, first, per_decade):
        broken += advance(t - S.labTime)
        equilibrate(S)
        if on_step:
            on_step(S)
    return broken
