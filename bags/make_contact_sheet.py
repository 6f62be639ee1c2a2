"""Contact sheet and class histograms of a SkyEye bag (read back from the bag itself).

Usage::

    .venv/bin/python bags/make_contact_sheet.py bags/sample_drive --out bags/sample_drive_contact_sheet.png

Each row of the sheet: the camera image, its FV labels, and the BEV ground truth of the same
stamp in the picture view (forward up, left on the left; black = unknown / outside the
camera's field of view). Prints the FV and BEV class histograms over every frame as Markdown.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from skyeye_core.classes import BEV_CLASSES, BEV_PALETTE, FV_CLASSES, FV_PALETTE, colorize  # noqa: E402
from skyeye_core.geometry import tensor_to_picture  # noqa: E402
from skyeye_ros.bag import BagReader, header_stamp_ns, load_topic_map  # noqa: E402
from skyeye_ros.convert import compressed_to_numpy, image_to_numpy, image_to_rgb, occupancy_to_bev  # noqa: E402


def _label(img: np.ndarray, text: str) -> np.ndarray:
    img = img.copy()
    (w, h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.5, 1)
    img[2:h + 10, 2:w + 10] = (img[2:h + 10, 2:w + 10] * 0.35).astype(np.uint8)  # dark box behind the text
    cv2.putText(img, text, (6, h + 5), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def _legend(width: int) -> np.ndarray:
    names = list(FV_CLASSES) + ["unlabelled"]
    colours = [tuple(int(c) for c in FV_PALETTE[i]) for i in range(len(FV_CLASSES))] + [(0, 0, 0)]
    bar = np.full((28, width, 3), 255, np.uint8)
    x = 6
    for name, col in zip(names, colours):
        cv2.rectangle(bar, (x, 7), (x + 14, 21), col, -1)
        cv2.rectangle(bar, (x, 7), (x + 14, 21), (90, 90, 90), 1)
        cv2.putText(bar, name, (x + 18, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (0, 0, 0), 1, cv2.LINE_AA)
        x += 24 + 8 * len(name)
    return bar


def read_frames(bag: Path) -> tuple[dict, list[int]]:
    """{stamp_ns: {"rgb", "fv", "bev"}} for every stamp with all three, and the sorted stamps."""
    tm = load_topic_map()
    frames: dict[int, dict] = {}
    topics = [tm.image, tm.image_compressed, tm.fv_semantic, tm.bev_gt]
    with BagReader(bag) as r:
        for topic, _msgtype, _, msg in r.messages([t for t in topics if t in r.topics]):
            f = frames.setdefault(header_stamp_ns(msg), {})
            if topic == tm.image:
                f["rgb"] = image_to_rgb(msg)
            elif topic == tm.image_compressed:
                f["rgb"] = compressed_to_numpy(msg)
            elif topic == tm.fv_semantic:
                f["fv"] = image_to_numpy(msg)
            else:
                f["bev"] = occupancy_to_bev(msg)[0].astype(np.uint8)  # -1 -> 255
    stamps = sorted(s for s, f in frames.items() if {"rgb", "fv", "bev"} <= f.keys())
    return frames, stamps


def contact_sheet(frames: dict, stamps: list[int], rows: int) -> np.ndarray:
    pick = np.linspace(0, len(stamps) - 1, rows).round().astype(int)
    out = []
    for k in pick:
        f = frames[stamps[k]]
        rgb, fv = f["rgb"], colorize(f["fv"], FV_PALETTE)
        h = rgb.shape[0]
        bev = colorize(tensor_to_picture(f["bev"]), BEV_PALETTE)
        bev = cv2.resize(bev, (int(round(bev.shape[1] * h / bev.shape[0])), h), interpolation=cv2.INTER_NEAREST)
        t = (stamps[k] - stamps[0]) / 1e9
        row = np.concatenate([_label(rgb, f"frame {k}  t={t:.1f} s"), np.full((h, 4, 3), 255, np.uint8),
                              _label(fv, "FV labels"), np.full((h, 4, 3), 255, np.uint8), _label(bev, "BEV GT")], axis=1)
        out += [row, np.full((4, row.shape[1], 3), 255, np.uint8)]
    sheet = np.concatenate(out[:-1], axis=0)
    return np.concatenate([sheet, _legend(sheet.shape[1])], axis=0)


def histograms(frames: dict, stamps: list[int]) -> str:
    fv = np.zeros(256, np.int64)
    bev = np.zeros(256, np.int64)
    for s in stamps:
        fv += np.bincount(frames[s]["fv"].ravel(), minlength=256)
        bev += np.bincount(frames[s]["bev"].ravel(), minlength=256)
    lines = [f"FV labels over {len(stamps)} frames ({fv.sum()} pixels):", "", "| class | pixels | % |", "|---|---:|---:|"]
    for i, n in enumerate(FV_CLASSES):
        lines.append(f"| {n} | {fv[i]} | {100 * fv[i] / fv.sum():.2f} |")
    lines.append(f"| unlabelled (255) | {fv[255]} | {100 * fv[255] / fv.sum():.2f} |")
    known = bev[: len(BEV_CLASSES)].sum()
    lines += ["", f"BEV GT over {len(stamps)} frames ({bev.sum()} cells; % of known cells, unknown = outside the FOV):", "",
              "| class | cells | % of known |", "|---|---:|---:|"]
    for i, n in enumerate(BEV_CLASSES):
        lines.append(f"| {n} | {bev[i]} | {100 * bev[i] / known:.2f} |")
    lines.append(f"| unknown (255) | {bev[255]} | ({100 * bev[255] / bev.sum():.1f} % of all cells) |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bag")
    ap.add_argument("--out", required=True, help="PNG to write")
    ap.add_argument("--rows", type=int, default=5)
    args = ap.parse_args()
    frames, stamps = read_frames(Path(args.bag))
    if not stamps:
        print(f"{args.bag}: no stamp with image, FV labels and BEV GT", file=sys.stderr)
        return 1
    sheet = contact_sheet(frames, stamps, args.rows)
    cv2.imwrite(args.out, cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    print(f"wrote {args.out} ({sheet.shape[1]}x{sheet.shape[0]})\n")
    print(histograms(frames, stamps))
    return 0


if __name__ == "__main__":
    sys.exit(main())
