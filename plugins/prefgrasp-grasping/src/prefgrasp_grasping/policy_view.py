"""What a grasp type's lower-level policy conditions on with ``task.policy_view = "grasp"``.

The local context s = [p_thumb, n_thumb, p_index, n_index] (12,) places the grasp in the world. With motion parameters
relative to the grasp frame (``omega_frame = "grasp"``, :mod:`.grasp_frame`) omega does not depend on where the grasp
is, only on its shape and on the table below it, so the policy's context features (Eq. 3.12) are computed on

    v(s) = [w, h_thumb, h_index, R^T n_thumb, R^T n_index]        (9,)

w = |p_index - p_thumb| the contact width, h the contacts' heights above the table top, R the grasp frame's rotation
(x from thumb to index, made horizontal; z up): invariant to the object's position and its turn about the vertical.
Features of s itself measure the position, which changes with every pose: at random poses every context is far from
every centre, and the policy's mean is one constant for all objects.
"""

from __future__ import annotations

import numpy as np

from .grasp_frame import grasp_frame

__all__ = ["VIEW_DIM", "grasp_view"]

VIEW_DIM = 9


def grasp_view(S: np.ndarray, table_top: float = 0.0) -> np.ndarray:
    """v(s) (module docstring) of every row of S (n, 12) -> (n, 9)."""
    S = np.atleast_2d(np.asarray(S, float))
    out = np.empty((S.shape[0], VIEW_DIM))
    for i, s in enumerate(S):
        _, R = grasp_frame(s)
        out[i, 0] = np.linalg.norm(s[6:9] - s[0:3])
        out[i, 1:3] = (s[2] - table_top, s[8] - table_top)
        out[i, 3:6] = R.T @ s[3:6]
        out[i, 6:9] = R.T @ s[9:12]
    return out
