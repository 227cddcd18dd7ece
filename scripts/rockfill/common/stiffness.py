"""The series rule of contact stiffness: two bodies in contact, each with its own stiffness,
act as two springs in series. Our engine's contact law (docs/linear-contact.md), the case
format, the stock-YADE mapping and the specimen's test box all use this one definition."""


def series(ka: float, kb: float) -> float:
    """The stiffness ka kb / (ka + kb) of two per-body stiffnesses in series (0 when both are 0)."""
    ka, kb = float(ka), float(kb)
    total = ka + kb
    return 0.0 if total == 0.0 else ka * kb / total
