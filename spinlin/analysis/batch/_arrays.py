"""Array helpers shared by the batch modules (leading batch axis N on every array).

Shapes and dtypes only: batched ``ModelParams`` selection and broadcasting, transposes, norms,
finiteness masks and the validation of batched matrix arguments (``ValueError`` naming the
argument).  No numerics of their own.
"""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np

from ...model.dynamics import ModelParams


def _batched_params(params: ModelParams, where: str) -> int:
    """Batch size of ``params`` (must have exactly one leading batch axis)."""
    if not isinstance(params, ModelParams):
        raise ValueError(f"{where}: params must be a ModelParams (from ModelParams.from_vehicles), got {type(params).__name__}")
    if np.ndim(params.mass) != 1:
        raise ValueError(
            f"{where}: params must carry exactly one leading batch axis (mass shape (N,)), got mass shape {np.shape(params.mass)}"
        )
    return int(np.shape(params.mass)[0])


def _take_params(params: ModelParams, idx) -> ModelParams:
    """Members ``idx`` of a batched ``ModelParams``."""
    return replace(params, **{f.name: getattr(params, f.name)[idx] for f in fields(params)
                              if isinstance(getattr(params, f.name), np.ndarray)})


def _expand_params(params: ModelParams, k: int = 1) -> ModelParams:
    """Insert ``k`` axes after the batch axis of every array field, so that (N, ...) broadcasts
    with arrays of shape (N, *k_axes, ...)."""
    def ex(a):
        a = np.asarray(a)
        return a.reshape(a.shape[:1] + (1,) * k + a.shape[1:])
    return replace(params, **{f.name: ex(getattr(params, f.name)) for f in fields(params)
                              if isinstance(getattr(params, f.name), np.ndarray)})


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def _mT(a):
    return np.swapaxes(a, -1, -2)


def _sym(a: np.ndarray) -> np.ndarray:
    return 0.5 * (a + _mT(a))


def _fro(a: np.ndarray) -> np.ndarray:
    """Frobenius norms of a batch (N, p, q) (faster than ``np.linalg.norm(axis=(1, 2))``)."""
    return np.sqrt(np.einsum("nij,nij->n", a, a))


def _trace(a: np.ndarray) -> np.ndarray:
    return np.einsum("nii->n", a)


def _finite(a: np.ndarray) -> np.ndarray:
    return np.isfinite(a).reshape(a.shape[0], -1).all(axis=1)


def _as_batch_pair(A, B, where: str) -> tuple[np.ndarray, np.ndarray]:
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    if A.ndim != 3 or A.shape[1] != A.shape[2]:
        raise ValueError(f"{where}: A must have shape (N, n, n), got {A.shape}")
    if B.ndim == 2 and B.shape == A.shape[:2]:
        B = B[..., None]
    if B.ndim != 3 or B.shape[:2] != A.shape[:2]:
        raise ValueError(f"{where}: B must have shape (N, n, m) = ({A.shape[0]}, {A.shape[1]}, m), got {B.shape}")
    return A, B


def _check_batch(name: str, a, shape_tail: tuple, N: int | None = None) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim != 1 + len(shape_tail) or a.shape[1:] != shape_tail or (N is not None and a.shape[0] != N):
        want = ("N" if N is None else str(N),) + tuple(str(s) for s in shape_tail)
        raise ValueError(f"{name} must have shape ({', '.join(want)}), got {a.shape}")
    return a


def _weights(name: str, W, N: int, k: int) -> np.ndarray:
    """(k, k) or (N, k, k) symmetric weight, broadcast to (N, k, k)."""
    W = np.asarray(W, dtype=float)
    if W.shape not in ((k, k), (N, k, k)):
        raise ValueError(f"{name} must have shape ({k}, {k}) or ({N}, {k}, {k}), got {W.shape}")
    if not np.all(np.isfinite(W)):
        raise ValueError(f"{name} must be finite")
    scale = max(float(np.max(np.abs(W))), 1e-300)
    if not np.allclose(W, _mT(W), rtol=0, atol=1e-12 * scale):
        raise ValueError(f"{name} must be symmetric")
    if float(np.min(np.linalg.eigvalsh(W))) < -1e-12 * scale:
        raise ValueError(f"{name} must be positive semidefinite")
    return np.broadcast_to(W, (N, k, k))
