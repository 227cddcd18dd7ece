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
the increments are the same numbers: the likelihood does not depend on which one computes.

The emulators use one exception (Coordinates): the readings of a run of wetting and hold stages
(the wetting of DU50.2 and the holds after it) are emulated as the strain since the reading
before the run, not since the previous reading. A packing collapses on flooding or not, and one
that collapses does so in the wetting increment, or in the first or second hold increment after
it: the timing is random. Increment by increment that is a rare, large step in a hold that no
Gaussian emulator covers; measured from before the wetting it is the one all-or-nothing
collapse, read at every reading after it."""
from dataclasses import dataclass
from functools import cached_property

import numpy as np

ANCHORED_PHASES = ("wetting", "hold")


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


@dataclass(frozen=True)
class Coordinates:
    """The emulated coordinates of a vector of readings: z_k = y_k - y_ref[k] (ref[k] < k; -1:
    z_k = y_k). D (z = D y) and its inverse M (y = M z) are unit lower-triangular, so an
    emulator's independent variances v of the coordinates give the readings the covariance
    M diag(v) M' (module docstring)."""
    ref: tuple

    @staticmethod
    def increments(blocks):
        """Each reading less the previous one of its block (to_increments)."""
        n = max(s.stop for s in blocks)
        ref = [-1] * n
        for s in blocks:
            for k in range(s.start + 1, s.stop):
                ref[k] = k - 1
        return Coordinates(tuple(ref))

    @staticmethod
    def anchored(blocks, phases, anchored=ANCHORED_PHASES):
        """increments, except that each run of readings in an anchored phase (all blocks' phases
        concatenated) refers to the reading before the run (-1 at the start of a block)."""
        ref = list(Coordinates.increments(blocks).ref)
        for s in blocks:
            anchor = None
            for k in range(s.start, s.stop):
                if phases[k] in anchored:
                    anchor = ref[k] if anchor is None else anchor
                    ref[k] = anchor
                else:
                    anchor = None
        return Coordinates(tuple(ref))

    @property
    def n(self):
        return len(self.ref)

    @cached_property
    def _D(self):
        D = np.eye(self.n)
        for k, r in enumerate(self.ref):
            if r >= 0:
                D[k, r] -= 1.0
        return D

    @cached_property
    def _M(self):
        M = np.eye(self.n)
        for k, r in enumerate(self.ref):
            if r >= 0:
                M[k] += M[r]
        return M

    def matrix(self):
        """D: the coordinates of readings y are D y (built once: emulators map every prediction)."""
        return self._D

    def inverse(self):
        """M = D^-1: readings from coordinates (unit lower-triangular)."""
        return self._M

    def to_coordinates(self, Y):
        return np.asarray(Y, float) @ self.matrix().T

    def to_readings(self, Z):
        return np.asarray(Z, float) @ self.inverse().T

    def readings_variance(self, var):
        """The variance of each reading when the coordinates' variances var (..., n) are independent."""
        return np.asarray(var, float) @ (self.inverse() ** 2).T

    def part(self, s):
        """The coordinates of the readings in slice s (a test), whose references lie within it."""
        if any(0 <= r < s.start for r in self.ref[s]):
            raise ValueError(f"readings {s.start}..{s.stop - 1} refer to readings before them")
        return Coordinates(tuple(r - s.start if r >= 0 else -1 for r in self.ref[s]))

    def is_increments(self):
        return all(r == (k - 1 if r >= 0 else -1) for k, r in enumerate(self.ref))
