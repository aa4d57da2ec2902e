"""What the model sees: view images with a normalised coordinate grid, contact sheets, visible labels.

The grid has a line every 0.1 in ``u`` (left -> right) and ``v`` (top -> bottom) with labelled ticks
0.0 ... 1.0 along the top (u) and the left (v) edges, so the model can read a target pixel's
normalised coordinates straight off the image. A grid line at ``u`` sits on pixel column
``u * (W - 1)`` of the *original* image; the drawing may be upscaled (``scale``) so the labels stay
legible at 320x240, which changes nothing about the coordinates since they are normalised.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

import cv2
import numpy as np

VIEW_ORDER: tuple[int, ...] = (0, 90, 180, 270)
VIEW_TITLES: dict[int, str] = {0: "front (0)", 90: "left (90)", 180: "back (180)", 270: "right (270)"}
DEFAULT_IGNORED_LABELS = frozenset({"background", "unknown", "robot"})

_FONT = cv2.FONT_HERSHEY_SIMPLEX


def _as_rgb(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2)
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        raise ValueError(f"expected an HxWx3 RGB image, got shape {img.shape}")
    img = img[..., :3]
    if img.dtype != np.uint8:
        img = np.clip(img, 0, 255).astype(np.uint8)
    return np.ascontiguousarray(img)


def grid_position(t: float, size: int) -> int:
    """Pixel index of normalised coordinate ``t`` on an axis of ``size`` pixels."""
    return int(round(float(t) * (size - 1)))


def _text(img: np.ndarray, text: str, org: tuple[int, int], scale: float, thickness: int = 1,
          color=(255, 255, 255)) -> None:
    # dark outline under light text: legible on any background
    cv2.putText(img, text, org, _FONT, scale, (0, 0, 0), thickness + 2, cv2.LINE_AA)
    cv2.putText(img, text, org, _FONT, scale, color, thickness, cv2.LINE_AA)


def _label(img, text, x, y, bw, bh, pad, th, font_scale, thickness) -> None:
    cv2.rectangle(img, (x, y), (x + bw - 1, y + bh - 1), (0, 0, 0), -1)
    cv2.putText(img, text, (x + pad, y + pad + th), _FONT, font_scale, (255, 255, 255), thickness, cv2.LINE_AA)


def draw_grid(rgb: np.ndarray, step: float = 0.1, scale: int | None = None) -> np.ndarray:
    """A copy of ``rgb`` with the normalised grid and tick labels drawn on it.

    ``scale``: integer upscaling before drawing (``None``: 2 for images narrower than 480 px, else 1).
    """
    img = _as_rgb(rgb)
    h0, w0 = img.shape[:2]
    if scale is None:
        scale = 2 if w0 < 480 else 1
    scale = max(1, int(scale))
    if scale > 1:
        img = cv2.resize(img, (w0 * scale, h0 * scale), interpolation=cv2.INTER_LINEAR)
    h, w = img.shape[:2]
    n = int(round(1.0 / step))
    ticks = [i / n for i in range(n + 1)]

    overlay = img.copy()
    for t in ticks:
        x, y = grid_position(t, w), grid_position(t, h)
        major = abs(t - 0.5) < 1e-9
        width = 2 if major else 1
        cv2.line(overlay, (x, 0), (x, h - 1), (0, 0, 0), width + 2)
        cv2.line(overlay, (0, y), (w - 1, y), (0, 0, 0), width + 2)
    for t in ticks:
        x, y = grid_position(t, w), grid_position(t, h)
        major = abs(t - 0.5) < 1e-9
        color = (255, 255, 0) if major else (255, 255, 255)
        width = 2 if major else 1
        cv2.line(overlay, (x, 0), (x, h - 1), color, width)
        cv2.line(overlay, (0, y), (w - 1, y), color, width)
    img = cv2.addWeighted(overlay, 0.5, img, 0.5, 0.0)

    font_scale = 0.3 * scale if scale > 1 else 0.3
    font_scale = min(font_scale, 0.6)
    thickness = 1
    (tw, th), base = cv2.getTextSize("0.0", _FONT, font_scale, thickness)
    pad = 1
    bw, bh = tw + 2 * pad + 1, th + base + 2 * pad
    for i, t in enumerate(ticks):
        label = f"{t:.1f}"
        # u ticks along the top edge, just right of their line (left of it for the last one)
        x = grid_position(t, w)
        bx = x + 1 if x + 1 + bw <= w else x - bw
        _label(img, label, bx, 0, bw, bh, pad, th, font_scale, thickness)
        # v ticks along the left edge, just below their line (above it for the last one)
        if i == 0:
            continue  # the top-left corner already reads 0.0
        y = grid_position(t, h)
        by = y + 1 if y + 1 + bh <= h else y - bh
        _label(img, label, 0, by, bw, bh, pad, th, font_scale, thickness)
    return img


def encode_png(rgb: np.ndarray, compression: int = 6) -> bytes:
    """PNG bytes of an RGB uint8 image (deterministic for identical pixels)."""
    img = _as_rgb(rgb)
    ok, buf = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, compression])
    if not ok:
        raise ValueError("PNG encoding failed")
    return buf.tobytes()


def decode_png(data: bytes) -> np.ndarray:
    """RGB uint8 image from PNG bytes (tests, contact sheets)."""
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError("not a decodable image")
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


# The same view is encoded up to three times a step (the recorder's file, the navigation prompt, the
# translator's prompt), at ~15 ms a PNG here: the last few results are kept, keyed by the pixels' digest
# (a digest of 230 kB costs ~0.2 ms), so each is drawn and compressed once. The bytes are the same ones.
_RECENT_GRID_PNGS: "OrderedDict[tuple, bytes]" = OrderedDict()
_RECENT_GRID_PNGS_MAX = 16


def grid_view_png(rgb: np.ndarray, step: float = 0.1, scale: int | None = None) -> bytes:
    """The image the model gets for one view: grid drawn, PNG-encoded."""
    img = np.ascontiguousarray(rgb)
    key = (hashlib.blake2b(img.data, digest_size=16).digest(), img.shape, img.dtype.str, step, scale)
    png = _RECENT_GRID_PNGS.get(key)
    if png is None:
        png = _RECENT_GRID_PNGS[key] = encode_png(draw_grid(img, step=step, scale=scale))
        if len(_RECENT_GRID_PNGS) > _RECENT_GRID_PNGS_MAX:
            _RECENT_GRID_PNGS.popitem(last=False)
    return png


# ---- visible labels (segmentation as a stand-in for recognition) ---------------------------------
@dataclass(frozen=True)
class VisibleLabel:
    name: str
    pixels: int
    fraction: float  # share of the view's pixels
    u: float  # centroid, normalised (0 left .. 1 right)
    v: float  # centroid, normalised (0 top .. 1 bottom)
    u_range: tuple[float, float]
    v_range: tuple[float, float]

    def describe(self) -> str:
        return (f"{self.name} (around u={self.u:.2f}, v={self.v:.2f}; "
                f"u {self.u_range[0]:.2f}-{self.u_range[1]:.2f}; {100 * self.fraction:.0f}% of the view)")

    def __str__(self) -> str:
        return self.describe()


def visible_labels(
    segmentation: np.ndarray,
    labels: Sequence[str],
    min_fraction: float = 0.005,
    ignore: Iterable[str] = DEFAULT_IGNORED_LABELS,
) -> list[VisibleLabel]:
    """Labels covering at least ``min_fraction`` of the view, largest first, with their extent."""
    seg = np.asarray(segmentation)
    if seg.ndim != 2:
        raise ValueError(f"segmentation must be HxW, got shape {seg.shape}")
    h, w = seg.shape
    total = h * w
    ignore = set(ignore)
    ids, counts = np.unique(seg, return_counts=True)
    out: list[VisibleLabel] = []
    for lid, count in zip(ids.tolist(), counts.tolist()):
        if lid < 0 or lid >= len(labels):
            continue
        name = labels[lid]
        if name in ignore or count < max(1, min_fraction * total):
            continue
        ys, xs = np.nonzero(seg == lid)
        uu, vv = xs / max(1, w - 1), ys / max(1, h - 1)
        out.append(VisibleLabel(
            name, int(count), count / total, float(uu.mean()), float(vv.mean()),
            (float(np.percentile(uu, 2)), float(np.percentile(uu, 98))),
            (float(np.percentile(vv, 2)), float(np.percentile(vv, 98))),
        ))
    # several ids may share a name only if the caller passes duplicate names; merge by keeping the largest
    merged: dict[str, VisibleLabel] = {}
    for lab in out:
        if lab.name not in merged or lab.pixels > merged[lab.name].pixels:
            merged[lab.name] = lab
    return sorted(merged.values(), key=lambda l: (-l.pixels, l.name))


# ---- contact sheet ---------------------------------------------------------------------------------
def contact_sheet(
    views: Mapping[int, np.ndarray] | Sequence[tuple[int, np.ndarray]],
    title: str | None = None,
    grid: bool = False,
    tile_width: int | None = None,
) -> np.ndarray:
    """A 2x2 sheet: front | left over back | right, each tile titled; missing views are grey."""
    items = dict(views.items() if isinstance(views, Mapping) else views)
    unknown = set(items) - set(VIEW_ORDER)
    if unknown:
        raise ValueError(f"view headings must be in {VIEW_ORDER}, got {sorted(unknown)}")
    if not items:
        raise ValueError("contact_sheet needs at least one view")
    imgs = {k: (draw_grid(v, scale=1) if grid else _as_rgb(v)) for k, v in items.items()}
    th_, tw_ = next(iter(imgs.values())).shape[:2]
    if tile_width:
        th_, tw_ = int(round(th_ * tile_width / tw_)), int(tile_width)
    bar = 22
    tiles = []
    for heading in VIEW_ORDER:
        tile = np.full((th_ + bar, tw_, 3), 40, np.uint8)
        if heading in imgs:
            im = imgs[heading]
            if im.shape[:2] != (th_, tw_):
                im = cv2.resize(im, (tw_, th_), interpolation=cv2.INTER_AREA)
            tile[bar:] = im
        else:
            tile[bar:] = 110
            _text(tile, "(no view)", (tw_ // 2 - 35, bar + th_ // 2), 0.5)
        _text(tile, VIEW_TITLES[heading], (6, bar - 6), 0.5)
        tiles.append(tile)
    sep = 4
    top = np.concatenate([tiles[0], np.full((th_ + bar, sep, 3), 0, np.uint8), tiles[1]], axis=1)
    bottom = np.concatenate([tiles[2], np.full((th_ + bar, sep, 3), 0, np.uint8), tiles[3]], axis=1)
    sheet = np.concatenate([top, np.full((sep, top.shape[1], 3), 0, np.uint8), bottom], axis=0)
    if title:
        head = np.full((26, sheet.shape[1], 3), 20, np.uint8)
        _text(head, title, (6, 18), 0.55)
        sheet = np.concatenate([head, sheet], axis=0)
    return sheet


def contact_sheet_png(views, title: str | None = None, grid: bool = False, tile_width: int | None = None) -> bytes:
    return encode_png(contact_sheet(views, title=title, grid=grid, tile_width=tile_width))


def view_for_prompt(view, min_fraction: float = 0.005, ignore: Iterable[str] = DEFAULT_IGNORED_LABELS,
                    scale: int | None = None) -> tuple[int, bytes, list[str]]:
    """``(heading, gridded PNG, visible-label texts)`` of a :class:`talk2escape.robot.interface.View`,
    the tuple the navigation prompt builders take."""
    labels = visible_labels(view.segmentation, view.frame.labels, min_fraction=min_fraction, ignore=ignore)
    return int(view.heading_deg), grid_view_png(view.rgb, scale=scale), [str(l) for l in labels]
