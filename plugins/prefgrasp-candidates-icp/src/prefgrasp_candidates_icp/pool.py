"""Cached candidates: a pool of Algorithm 2's per-patch results for one (grasp type, object, template version).

Pool entry i is the candidate of the partial cloud around surface point c_i (object frame,
:func:`~.matching.match_patch`), with c_1..c_M (M = pool size) drawn uniformly from the object's cloud by a stream
seeded by (seed, object name, option, template version). Entries are matched lazily, each at most once, the first
time a draw needs it, so no call costs more ICP runs than uncached Algorithm 2 would, and a warm pool costs none.

A call for m = max(n, n_patches) candidates walks a uniformly random permutation of the pool (the caller's rng) and
takes the first m valid entries (a patch too small or degenerate to register is invalid); the n of lowest d among
them are returned (ties: walk order), mapped to the world frame.

Why this is Algorithm 2 in distribution: the per-patch procedure is deterministic given its centre (ICP here has no
randomness), so c_1..c_M iid uniform make the entries iid draws of "sample p_i ⊂ P, match it, compute s_i". The walk's
permutation is independent of the entries' values, so the first m valid entries are a uniformly random m-subset of
the valid ones, i.e. m iid draws of that procedure conditioned on the patch being valid -- exactly what one call of
Algorithm 2 with m patches (rejecting invalid patches) returns. The deviation: successive calls share the finite
pool, so their candidates are not independent, and one (type, object, version) offers at most M distinct candidates;
with M well above m this matters little, and a template refresh starts a new pool.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from prefgrasp_core.interfaces import LocalContext

from .matching import PatchMatch

__all__ = ["CandidatePool", "to_world"]


class CandidatePool:
    """``centres`` (M,) indices into the object's cloud; ``compute(centre)`` -> PatchMatch | None."""

    def __init__(self, centres: np.ndarray, compute: Callable[[int], PatchMatch | None]):
        self.centres = np.asarray(centres, dtype=np.int64)
        self._compute = compute
        self._entries: dict[int, PatchMatch | None] = {}

    def __len__(self) -> int:
        return len(self.centres)

    @property
    def n_matched(self) -> int:
        """Entries matched so far (valid or not)."""
        return len(self._entries)

    def entry(self, i: int) -> PatchMatch | None:
        if i not in self._entries:
            self._entries[i] = self._compute(int(self.centres[i]))
        return self._entries[i]

    def draw(self, m: int, rng: np.random.Generator) -> list[tuple[int, PatchMatch]]:
        """The first ``m`` valid entries (pool index, match) of a random permutation of the pool, in walk order;
        fewer if the pool has fewer valid entries."""
        out = []
        for i in rng.permutation(len(self.centres)):
            e = self.entry(int(i))
            if e is not None:
                out.append((int(i), e))
                if len(out) == m:
                    break
        return out


def to_world(match: PatchMatch, index: int, R: np.ndarray, t: np.ndarray, error: float) -> LocalContext:
    """The object-frame candidate as a LocalContext in the world frame (object at rotation R (3, 3), position t),
    with matching error ``error`` (the generator's normalised d; ``info["matching_error_m"]`` keeps d in metres)."""
    s = match.s
    s_world = np.concatenate([R @ s[0:3] + t, R @ s[3:6], R @ s[6:9] + t, R @ s[9:12]])
    info = dict(match.info)
    info["patch"] = index
    info["matching_error_m"] = match.error
    info["mapped_contacts"] = (np.asarray(info["mapped_contacts"]) @ R.T + t).tolist()
    info["mapped_normals"] = (np.asarray(info["mapped_normals"]) @ R.T).tolist()
    info["patch_centre"] = (R @ np.asarray(info["patch_centre"]) + t).tolist()
    return LocalContext(s=s_world, matching_error=float(error), info=info)
