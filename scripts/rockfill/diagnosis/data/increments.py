"""Readings and their increments (docs/diagnosis.md, "Increments").

The readings of a test are cumulative (eps_v from seating), so a packing that is softer early on
shifts every later reading: in the cumulative readings the seed-to-seed noise is one large
common offset, and a collapse or a creep step is small beside it. The increments (each reading
less the previous one of its test; the first reading as it is) are nearly independent from one
packing to the next, and a step shows in one increment. So the seed covariance is estimated on
the increments (their correlation shrunk towards the identity), each increment gets its own GP,
and the emulators' errors are independent per increment; the covariances of the readings follow
as C = T C_inc T', T the lower-triangular matrix of ones (the cumulative sum).

T is unit lower-triangular, so chol(T C T') = T chol(C) and the innovations of the readings and of
the increments are the same numbers: the likelihood does not depend on which one computes."""
import numpy as np


def to_increments(Y, blocks):
    """Each reading less the previous one of its block (tests, as slices of the last axis)."""
    Y = np.asarray(Y, float)
    Z = Y.copy()
    for s in blocks:
        part = Y[..., s]
        Z[..., s] = np.diff(part, axis=-1, prepend=np.zeros(part.shape[:-1] + (1,)))
    return Z


def to_cumulative(Z, blocks):
    """The inverse of to_increments: the running sum within each block."""
    Z = np.asarray(Z, float)
    Y = Z.copy()
    for s in blocks:
        Y[..., s] = np.cumsum(Z[..., s], axis=-1)
    return Y


def cumulative_covariance(C_inc):
    """T C_inc T' (C_inc a matrix, or a vector of independent variances)."""
    C_inc = np.asarray(C_inc, float)
    if C_inc.ndim == 1:
        C_inc = np.diag(C_inc)
    T = np.tril(np.ones_like(C_inc))
    return T @ C_inc @ T.T


def increment_covariance(C):
    """D C D' (D = T^-1, the difference matrix): a covariance of readings, in increments."""
    C = np.asarray(C, float)
    D = np.eye(len(C)) - np.eye(len(C), k=-1)
    return D @ C @ D.T
