"""Images for people: colour-mapped depth, coloured segmentation, contact sheets."""

from __future__ import annotations

import cv2
import numpy as np

from talk2escape.robot.interface import View

_NAMES = {0: "front", 90: "left", 180: "back", 270: "right"}


def depth_to_color(depth: np.ndarray, d_max: float = 8.0) -> np.ndarray:
    """Turbo colour map of depth (near = red, far = blue); no-return pixels black."""
    d = np.clip(depth / d_max, 0.0, 1.0)
    img = cv2.applyColorMap((255 * (1.0 - d)).astype(np.uint8), cv2.COLORMAP_TURBO)[..., ::-1]
    img[depth <= 0] = 0
    return np.ascontiguousarray(img)


def segmentation_to_color(seg: np.ndarray) -> np.ndarray:
    """A stable colour per label id (golden-ratio hue walk); background black."""
    ids = np.arange(int(seg.max()) + 1)
    hue = ((ids * 0.618033988749895) % 1.0 * 179).astype(np.uint8)
    hsv = np.stack([hue, np.full_like(hue, 200), np.full_like(hue, 230)], axis=-1)[None]
    lut = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0]
    lut[0] = 0
    return lut[seg]


def _caption(img: np.ndarray, text: str) -> np.ndarray:
    img = img.copy()
    cv2.putText(img, text, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def _label_legend(seg: np.ndarray, labels: tuple[str, ...], height: int) -> np.ndarray:
    """A small legend column listing the labels visible in a segmentation image."""
    present = [i for i in np.unique(seg) if i != 0]
    colors = segmentation_to_color(np.array(present, dtype=np.int32)) if present else []
    img = np.full((height, 110, 3), 255, np.uint8)
    for row, (i, c) in enumerate(zip(present, colors)):
        y = 14 + 16 * row
        if y > height - 4:
            break
        cv2.rectangle(img, (4, y - 10), (16, y + 2), tuple(int(v) for v in c), -1)
        cv2.putText(img, labels[i], (20, y), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    return img


def contact_sheet(views: list[View], d_max: float = 8.0) -> np.ndarray:
    """One row per view: RGB | depth | segmentation | legend."""
    rows = []
    for v in views:
        name = f"{v.heading_deg} deg ({_NAMES.get(v.heading_deg, '?')})"
        rows.append(np.hstack([
            _caption(v.rgb, name),
            _caption(depth_to_color(v.depth, d_max), "depth"),
            _caption(segmentation_to_color(v.segmentation), "labels"),
            _label_legend(v.segmentation, v.frame.labels, v.rgb.shape[0]),
        ]))
    return np.vstack(rows)
