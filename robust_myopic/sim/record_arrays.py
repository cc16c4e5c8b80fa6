"""The per-cycle certified sets of a run record as flat NPZ arrays, and back."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..certificate import CertifiedSet

__all__ = ["certificate_arrays", "certificates"]

#: Check-point labels by their NPZ code.
_LABELS = ("path", "point", "tube")


def certificate_arrays(cycles: Sequence[Any]) -> dict[str, np.ndarray]:
    """The per-cycle certified sets as flat NPZ arrays (``cert_*``; generators zero-padded to
    the largest K, which adds nothing to a set)."""
    certs = [(i, c.certificate) for i, c in enumerate(cycles) if c.certificate is not None]
    if not certs:
        return {}
    K = max(c.generators.shape[-1] for _, c in certs)
    dim = certs[0][1].centers.shape[-1]
    gens = [np.concatenate([c.generators, np.zeros((c.n_points, dim, K - c.generators.shape[-1]))],
                           axis=-1) for _, c in certs]
    specs = [(i, j, off, dur) for i, c in certs
             for j, (off, dur) in enumerate(zip(c.offsets, c.durations, strict=True))]
    return {
        "cert_cycle": np.array([i for i, c in certs for _ in range(c.n_points)], dtype=int),
        "cert_u": np.array([c.u for _, c in certs]),
        "cert_times": np.concatenate([c.times for _, c in certs]),
        "cert_flown": np.concatenate([c.flown for _, c in certs]),
        "cert_centers": np.concatenate([c.centers for _, c in certs]),
        "cert_generators": np.concatenate(gens),
        "cert_radius": np.concatenate([c.model_radius for _, c in certs]),
        "cert_spec": np.concatenate([c.spec for _, c in certs]),
        "cert_label": np.array([_LABELS.index(lab) for _, c in certs for lab in c.labels],
                               dtype=int),
        "cert_schedule_cycle": np.array([s[0] for s in specs], dtype=int),
        "cert_schedule_spec": np.array([s[1] for s in specs], dtype=int),
        "cert_schedule_rows": np.array([s[2].shape[0] for s in specs], dtype=int),
        "cert_schedule_offsets": np.concatenate([s[2] for s in specs]),
        "cert_schedule_durations": np.concatenate([s[3] for s in specs]),
    }


def certificates(arrays: Any, cycles: list[dict[str, Any]]) -> list[CertifiedSet | None]:
    """Rebuild the per-cycle certified sets from :func:`_certificate_arrays`."""
    out: list[CertifiedSet | None] = [None] * len(cycles)
    if "cert_cycle" not in arrays:
        return out
    which = arrays["cert_cycle"]
    rows = np.concatenate([[0], np.cumsum(arrays["cert_schedule_rows"])])
    sched_cycle = arrays["cert_schedule_cycle"]
    for n, i in enumerate(np.unique(which)):
        sel = which == i
        meta = cycles[int(i)]["certificate"]
        K = int(sum(meta["blocks"]))
        own = np.flatnonzero(sched_cycle == i)
        labels = tuple(_LABELS[int(k)] for k in arrays["cert_label"][sel])
        out[int(i)] = CertifiedSet(
            u=arrays["cert_u"][n], times=arrays["cert_times"][sel], labels=labels,
            flown=arrays["cert_flown"][sel], centers=arrays["cert_centers"][sel],
            generators=arrays["cert_generators"][sel][..., :K], blocks=tuple(meta["blocks"]),
            model_radius=arrays["cert_radius"][sel],
            model_error_bounded=bool(meta["model_error_bounded"]),
            offsets=tuple(arrays["cert_schedule_offsets"][rows[k]:rows[k + 1]] for k in own),
            durations=tuple(arrays["cert_schedule_durations"][rows[k]:rows[k + 1]]
                            for k in own),
            spec=arrays["cert_spec"][sel])
    return out
