"""Pictures of a replay: one sheet per N-th frame, error / comparison maps, the replay video.

Every BEV panel is in the picture view (forward up, left on the left; :func:`skyeye_core.geometry.tensor_to_picture`)
with the model metadata's palette, unknown black. Map colours (docs/replay.md):

* error map (one model): :data:`RIGHT` light grey where prediction == GT, :data:`WRONG` red where it differs
  (a cell left without a class counts as wrong), black where the GT is unknown;
* comparison map (``--compare``, the paper's improvement-map colours): :data:`ONLY_THIS` green where only this model
  is right, :data:`ONLY_OTHER` blue where only the other model is right, :data:`WRONG` red where both are wrong,
  :data:`RIGHT` grey where both are right, black where the GT is unknown.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from skyeye_core.atomic import atomic_write_bytes
from skyeye_core.classes import IGNORE_ID
from skyeye_core.geometry import tensor_to_picture

__all__ = ["RIGHT", "WRONG", "ONLY_THIS", "ONLY_OTHER", "UNKNOWN", "error_map", "compare_map", "Panel",
           "frame_sheet", "video_frame", "write_png", "VideoWriter", "gif_palette", "PANEL_MAX_H", "TITLE_H"]

RIGHT = (190, 190, 190)
WRONG = (220, 30, 30)
ONLY_THIS = (30, 170, 60)
ONLY_OTHER = (40, 90, 230)
UNKNOWN = (0, 0, 0)
PANEL_MAX_H = 384  # BEV panels are shrunk (nearest) to at most this height; the lite grid is 352
TITLE_H = 22
_MIN_SHEET_W = 704
_BG = (255, 255, 255)


def _colour_where(shape: tuple[int, int], masks_colours: list[tuple[np.ndarray, tuple[int, int, int]]]) -> np.ndarray:
    out = np.zeros((*shape, 3), np.uint8)
    for mask, colour in masks_colours:
        out[mask] = colour
    return out


def error_map(pred_zx: np.ndarray, gt_zx: np.ndarray) -> np.ndarray:
    """(Z, X, 3) uint8 RGB picture view: grey right, red wrong, black where GT is unknown (255)."""
    known = gt_zx != IGNORE_ID
    right = known & (pred_zx == gt_zx)
    return tensor_to_picture(_colour_where(gt_zx.shape, [(right, RIGHT), (known & ~right, WRONG)]))


def compare_map(pred_zx: np.ndarray, other_zx: np.ndarray, gt_zx: np.ndarray) -> np.ndarray:
    """(Z, X, 3) uint8 RGB picture view of this model vs another: green only this right, blue only the other right,
    red both wrong, grey both right, black GT unknown."""
    known = gt_zx != IGNORE_ID
    a = known & (pred_zx == gt_zx)
    b = known & (other_zx == gt_zx)
    return tensor_to_picture(_colour_where(gt_zx.shape, [(a & b, RIGHT), (a & ~b, ONLY_THIS), (~a & b, ONLY_OTHER),
                                                         (known & ~a & ~b, WRONG)]))


@dataclass(frozen=True)
class Panel:
    """One titled BEV picture of a sheet: ``image`` (h, w, 3) RGB picture view."""

    title: str
    image: np.ndarray


def _title(canvas: np.ndarray, text: str, x: int, y: int) -> None:
    cv2.putText(canvas, text, (x + 4, y + TITLE_H - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)


def frame_sheet(rgb: np.ndarray, panels: list[Panel], caption: str = "") -> tuple[np.ndarray, dict]:
    """One picture of a frame: the FV image on top (scaled to the sheet width), the BEV panels in a row below.

    Args:
        rgb: (H, W, 3) uint8 camera image.
        panels: BEV pictures, all the same size (Zp, Xp, 3); shrunk with nearest neighbour to
            :data:`PANEL_MAX_H` rows when taller.
        caption: text in the title bar of the FV image.
    Returns:
        ``(sheet (H_s, W_s, 3) uint8 RGB, layout)`` with ``layout = {"fv": (x, y, w, h), "<title>": (x, y, w, h)}``
        the pixel rectangle of each picture (without its title bar). ``W_s = max(704, n * w_panel)``,
        ``H_s = TITLE_H + h_fv + TITLE_H + h_panel``.
    """
    if not panels:
        raise ValueError("frame_sheet: at least one BEV panel")
    ph, pw = panels[0].image.shape[:2]
    scale = min(1.0, PANEL_MAX_H / ph)
    ph_s, pw_s = max(1, int(round(ph * scale))), max(1, int(round(pw * scale)))
    width = max(_MIN_SHEET_W, pw_s * len(panels))
    fh = max(1, int(round(rgb.shape[0] * width / rgb.shape[1])))
    sheet = np.full((TITLE_H + fh + TITLE_H + ph_s, width, 3), _BG, np.uint8)
    sheet[TITLE_H:TITLE_H + fh] = cv2.resize(rgb, (width, fh), interpolation=cv2.INTER_AREA
                                             if width < rgb.shape[1] else cv2.INTER_LINEAR)
    layout = {"fv": (0, TITLE_H, width, fh)}
    _title(sheet, caption or "camera", 0, 0)
    x0 = (width - pw_s * len(panels)) // 2
    y0 = TITLE_H + fh + TITLE_H
    for i, p in enumerate(panels):
        if p.image.shape[:2] != (ph, pw):
            raise ValueError(f"frame_sheet: panel {p.title!r} is {p.image.shape[:2]}, expected {(ph, pw)}")
        img = p.image if scale == 1.0 else cv2.resize(p.image, (pw_s, ph_s), interpolation=cv2.INTER_NEAREST)
        x = x0 + i * pw_s
        sheet[y0:y0 + ph_s, x:x + pw_s] = img
        _title(sheet, p.title, x, y0 - TITLE_H)
        layout[p.title] = (x, y0, pw_s, ph_s)
    return sheet, layout


def video_frame(rgb: np.ndarray, bev_picture: np.ndarray, height: int = 144) -> np.ndarray:
    """The FV image beside the BEV prediction, both ``height`` pixels tall (width rounded to even)."""
    fw = int(round(rgb.shape[1] * height / rgb.shape[0]))
    bw = int(round(bev_picture.shape[1] * height / bev_picture.shape[0]))
    fv = cv2.resize(rgb, (fw, height), interpolation=cv2.INTER_AREA)
    bev = cv2.resize(bev_picture, (bw, height), interpolation=cv2.INTER_NEAREST)
    out = np.concatenate([fv, np.full((height, 4, 3), 255, np.uint8), bev], axis=1)
    if out.shape[1] % 2:
        out = out[:, :-1]
    return np.ascontiguousarray(out)


def write_png(path: Path, rgb: np.ndarray) -> None:
    """Write an RGB picture as PNG (via a temporary name, so no half-written file stays)."""
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise OSError(f"{path}: PNG encoding failed")
    atomic_write_bytes(path, buf.tobytes())


def gif_palette(extra_rgb=(), sample_rgb: np.ndarray | None = None) -> np.ndarray:
    """(256, 3) uint8 GIF palette: the ``extra_rgb`` colours (e.g. the class palette) and the map colours exactly,
    then the median-cut colours of ``sample_rgb`` (e.g. the first video frame), else a 6x6x6 cube and greys."""
    fixed = np.asarray([tuple(int(v) for v in c) for c in extra_rgb]
                       + [UNKNOWN, _BG, RIGHT, WRONG, ONLY_THIS, ONLY_OTHER], np.uint8).reshape(-1, 3)
    free = 256 - len(fixed)
    if sample_rgb is not None:
        from PIL import Image

        q = Image.fromarray(np.ascontiguousarray(sample_rgb)).quantize(colors=free, method=Image.Quantize.MEDIANCUT)
        rest = np.asarray(q.getpalette()[:3 * free], np.uint8).reshape(-1, 3)
    else:
        cube = np.stack(np.meshgrid(*[np.linspace(0, 255, 6)] * 3, indexing="ij"), -1).reshape(-1, 3)
        rest = np.round(cube).astype(np.uint8)
    pal = np.concatenate([fixed, rest])[:256]
    if len(pal) < 256:
        greys = np.linspace(0, 255, 256 - len(pal)).round().astype(np.uint8)
        pal = np.concatenate([pal, np.stack([greys] * 3, 1)])
    return pal


@lru_cache(maxsize=4)
def _palette_lut_cached(palette_bytes: bytes) -> np.ndarray:
    palette = np.frombuffer(palette_bytes, np.uint8).reshape(-1, 3)
    c = (np.arange(32) * 8 + 4).astype(np.float32)
    cells = np.stack(np.meshgrid(c, c, c, indexing="ij"), -1).reshape(-1, 3)
    pal = palette.astype(np.float32)
    d = (pal ** 2).sum(1)[None] - 2.0 * cells @ pal.T  # |cell - pal|^2 up to the cell's own |cell|^2
    lut = np.argmin(d, axis=1).astype(np.uint8)
    lut = lut.reshape(32, 32, 32)
    for i in range(len(palette) - 1, -1, -1):  # where two entries share a cell, the earlier one wins
        r, g, b = (int(v) >> 3 for v in palette[i])
        lut[r, g, b] = i
    lut.setflags(write=False)
    return lut


def _palette_lut(palette: np.ndarray) -> np.ndarray:
    """(32, 32, 32) uint8: index of the nearest palette colour of every 5-bit RGB cell (its centre); the palette's
    own colours map to themselves (the class colours stay exact)."""
    return _palette_lut_cached(np.ascontiguousarray(palette, np.uint8).tobytes())


class VideoWriter:
    """Collects :func:`video_frame` pictures and writes ``replay.gif`` (Pillow) or ``replay.mp4`` (OpenCV, mp4v).

    GIF plays in every browser; OpenCV's pip build has no H.264 encoder, so its MP4 (MPEG-4 part 2) plays in
    desktop players but not in Chromium. GIF frames are mapped to one palette (:func:`gif_palette`: the class
    colours exactly, the median-cut colours of the first frame for the camera image) through a 5-bit lookup
    table as they arrive (~1 ms a frame; Pillow's per-frame quantiser costs ~100 ms). At most ``max_frames`` frames are kept (every other one is
    dropped whenever the limit is reached, and the frame rate halves with it).
    """

    def __init__(self, kind: str = "gif", fps: float = 10.0, max_frames: int = 600, class_rgb=()) -> None:
        if kind not in ("gif", "mp4", "none"):
            raise ValueError(f"video kind {kind!r}: expected gif, mp4 or none")
        self.kind = kind
        self.fps = float(fps)
        self.max_frames = int(max_frames)
        self.frames: list[np.ndarray] = []
        self._stride = 1
        self._seen = 0
        self.class_rgb = tuple(class_rgb)
        self.palette: np.ndarray | None = None  # GIF: made from the first frame
        self._lut: np.ndarray | None = None

    def add(self, frame_rgb: np.ndarray) -> None:
        if self.kind == "none":
            return
        if self._seen % self._stride == 0:
            if self.kind == "gif":
                if self._lut is None:
                    self.palette = gif_palette(self.class_rgb, frame_rgb)
                    self._lut = _palette_lut(self.palette)
                q = frame_rgb >> 3
                frame_rgb = self._lut[q[..., 0], q[..., 1], q[..., 2]]
            self.frames.append(frame_rgb)
            if len(self.frames) >= self.max_frames:  # keep every other frame from now on
                self.frames = self.frames[::2]
                self._stride *= 2
        self._seen += 1

    @property
    def filename(self) -> str | None:
        return None if self.kind == "none" or not self.frames else f"replay.{self.kind}"

    def write(self, out_dir: Path) -> str | None:
        """Write the video into ``out_dir``; returns its file name (None when there is nothing to write)."""
        name = self.filename
        if name is None:
            return None
        path = Path(out_dir) / name
        fps = self.fps / self._stride
        if self.kind == "gif":
            from PIL import Image

            flat = self.palette.reshape(-1).tolist()
            imgs = []
            for f in self.frames:
                im = Image.frombytes("P", (f.shape[1], f.shape[0]), f.tobytes())
                im.putpalette(flat)
                imgs.append(im)
            imgs[0].save(path, save_all=True, append_images=imgs[1:], duration=int(round(1000 / fps)), loop=0,
                         optimize=False)
        else:
            h, w = self.frames[0].shape[:2]
            vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
            if not vw.isOpened():
                raise OSError(f"{path}: OpenCV cannot write MP4 (mp4v) here; use --video gif")
            for f in self.frames:
                vw.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
            vw.release()
        return name
