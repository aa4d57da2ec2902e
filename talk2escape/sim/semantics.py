"""Semantic labels for the camera's segmentation output.

Convention: a geom's label is the part of its name before the first ``/``
(``"sofa/2/seat"`` -> ``"sofa"``). Robot geoms are labelled ``robot``; unnamed geoms ``unknown``.
The label vocabulary of a compiled model is fixed at compile time, so a segmentation image stores
small integer ids and :class:`LabelMap` turns them back into names.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

UNKNOWN = "unknown"
BACKGROUND = "background"  # sky / nothing hit


def label_of(geom_name: str | None) -> str:
    if not geom_name:
        return UNKNOWN
    return geom_name.split("/", 1)[0]


def geom_name(label: str, *parts: object) -> str:
    """Name a geom so that :func:`label_of` recovers ``label``."""
    if "/" in label:
        raise ValueError(f"semantic label {label!r} must not contain '/'")
    return "/".join([label, *map(str, parts)])


@dataclass(frozen=True)
class LabelMap:
    """Label vocabulary of one compiled model: id 0 is background, then sorted label names."""

    names: tuple[str, ...]
    geom_label_ids: np.ndarray  # (ngeom,) int32, label id of each geom

    @classmethod
    def from_model(cls, model: mujoco.MjModel, robot_geoms: set[int] | frozenset[int] = frozenset()) -> "LabelMap":
        labels = []
        for gid in range(model.ngeom):
            labels.append("robot" if gid in robot_geoms else label_of(model.geom(gid).name))
        names = (BACKGROUND, *sorted(set(labels)))
        index = {n: i for i, n in enumerate(names)}
        return cls(names, np.array([index[l] for l in labels], dtype=np.int32))

    def id(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"label {name!r} is not in this scene (labels: {', '.join(self.names)})") from None

    def segment(self, objid_objtype: np.ndarray) -> np.ndarray:
        """Turn MuJoCo's (objid, objtype) segmentation render into label ids (H, W) int32."""
        objid = objid_objtype[..., 0]
        objtype = objid_objtype[..., 1]
        out = np.zeros(objid.shape, dtype=np.int32)
        is_geom = (objtype == int(mujoco.mjtObj.mjOBJ_GEOM)) & (objid >= 0)
        out[is_geom] = self.geom_label_ids[objid[is_geom]]
        return out

    def names_in(self, seg: np.ndarray, min_pixels: int = 1) -> list[str]:
        ids, counts = np.unique(seg, return_counts=True)
        return [self.names[i] for i, c in zip(ids, counts) if c >= min_pixels and i != 0]
