"""A legend drawn into a picture of the workstation: what the blue line and the green arrow are.

The overlay's geoms (`forcetrace.render.scene`) carry no text, so every picture or video frame
that shows them gets a small key in its top-left corner: the recorded contour with its number of
points, and the force arrow with the newest contact force [oz] and its scale.
"""

from __future__ import annotations

import numpy as np

from forcetrace.render.scene import ARROW_M_PER_N, CONTOUR_RGBA, FORCE_RGBA
from forcetrace.units import NEWTONS_PER_OZF

MIN_FONT_PX = 11
"""Smallest legend font size [pixels]."""


def _rgb(rgba: tuple[float, ...]) -> tuple[int, int, int]:
    return tuple(int(round(255 * c)) for c in rgba[:3])  # type: ignore[return-value]


LAST_CONTACT_RGB = (150, 150, 150)
"""Swatch of the "last contact" row (no arrow: the probe has lifted off)."""


def legend_lines(*, points: int, force_oz: float | None,
                 last_contact_oz: float | None = None) -> list[tuple[str, tuple[int, int, int]]]:
    """The legend's rows: text and swatch colour (RGB 0..255); the force row only with an arrow
    (`force_oz`), else a "last contact" row when the probe has lifted off."""
    mm_per_oz = ARROW_M_PER_N * NEWTONS_PER_OZF * 1e3
    rows = [(f"recorded contour ({points} point{'' if points == 1 else 's'})", _rgb(CONTOUR_RGBA))]
    if force_oz is not None:
        rows.append((f"force on the part {force_oz:.1f} oz (arrow {mm_per_oz:.1f} mm/oz)",
                     _rgb(FORCE_RGBA)))
    elif last_contact_oz is not None:
        rows.append((f"last contact {last_contact_oz:.1f} oz (probe lifted off)", LAST_CONTACT_RGB))
    return rows


def draw_legend(rgb: np.ndarray, *, points: int, force_oz: float | None,
                last_contact_oz: float | None = None) -> np.ndarray:
    """The picture with the legend in its top-left corner (a new array; `rgb` is not changed).

    Args:
        rgb: Picture, shape (height, width, 3), uint8.
        points: Points in the drawn contour.
        force_oz: |F| of the drawn force arrow [oz], or None when no arrow is drawn.
        last_contact_oz: |F| of the last contact [oz] when contact is gone (no arrow), or None.
    """
    from PIL import Image, ImageDraw, ImageFont

    image = Image.fromarray(np.ascontiguousarray(rgb))
    size = max(MIN_FONT_PX, image.height // 28)
    font = ImageFont.load_default(size=size)
    rows = legend_lines(points=points, force_oz=force_oz, last_contact_oz=last_contact_oz)
    pad, swatch, line = size // 2, 2 * size, int(size * 1.4)
    width = max(int(font.getlength(text)) for text, _ in rows) + swatch + 3 * pad
    box = Image.new("RGBA", image.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(box)
    draw.rectangle((pad, pad, pad + width, pad + len(rows) * line + pad), fill=(255, 255, 255, 200))
    for i, (text, colour) in enumerate(rows):
        y = 2 * pad + i * line + size // 2
        x0 = 2 * pad
        draw.line((x0, y, x0 + swatch, y), fill=colour + (255,), width=max(2, size // 5))
        if i == 1 and force_oz is not None:  # an arrow head for the force
            draw.polygon([(x0 + swatch, y), (x0 + swatch - size // 2, y - size // 3),
                          (x0 + swatch - size // 2, y + size // 3)], fill=colour + (255,))
        draw.text((x0 + swatch + pad, y), text, fill=(20, 20, 20, 255), font=font, anchor="lm")
    return np.asarray(Image.alpha_composite(image.convert("RGBA"), box).convert("RGB"))
