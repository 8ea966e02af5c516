"""How frames are drawn: the two styles, their colours, and colour parsing.

``debug`` (the default) is the paper's figures: pink region, green outline, white skeleton
and red control circles on a dark background, with the time as a title; ``clean`` is for
animation, the filled shapes with their outline only, no title. The region of each curve
takes the ``color`` of its scene entry (``summary.json``'s ``colors``) where one is given.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..reader import RenderError

BACKGROUND = "#1b1b1f"
REGION = "#f4a6c0"
OUTLINE = "#35d04f"
SKELETON = "#ffffff"
DISKS = "#ff3030"
CLEAN_BACKGROUND = "#ffffff"
PANEL_PIXELS = 640
STYLES = ("debug", "clean")


def parse_color(text: str, what: str = "colour") -> tuple[float, float, float, float]:
    """RGBA in [0, 1] of ``"#rrggbb"``, ``"#rgb"``, a matplotlib colour name or ``"transparent"``.

    Raises
    ------
    RenderError
        If the text is no colour.
    """
    if isinstance(text, str) and text.strip().lower() in ("transparent", "none"):
        return (0.0, 0.0, 0.0, 0.0)
    try:
        from matplotlib.colors import to_rgba

        return tuple(float(c) for c in to_rgba(text))
    except ImportError:  # pragma: no cover - matplotlib is part of the render extra
        value = str(text).lstrip("#")
        if len(value) == 3:
            value = "".join(2 * c for c in value)
        try:
            return tuple(int(value[i : i + 2], 16) / 255 for i in (0, 2, 4)) + (1.0,)
        except ValueError:
            pass
    except ValueError:
        pass
    raise RenderError(f"{what} {text!r}: not a colour (#rrggbb, a name, or transparent)")


def _hex(rgba) -> str:
    return "#" + "".join(f"{round(255 * c):02x}" for c in rgba[:3])


def _darker(color: str, amount: float = 0.45) -> str:
    rgba = parse_color(color)
    return _hex([c * (1 - amount) for c in rgba[:3]])


@dataclass(frozen=True)
class Style:
    """How frames are drawn.

    Attributes
    ----------
    name : {"debug", "clean"}
    background : str or None
        ``"#rrggbb"``; None is transparent.
    """

    name: str = "debug"
    background: str | None = BACKGROUND

    @property
    def debug(self) -> bool:
        return self.name == "debug"

    def fill(self, colors, curve: int) -> str:
        """Fill colour of curve ``curve`` (its scene colour, else the region pink)."""
        if colors and curve < len(colors) and colors[curve]:
            return _hex(parse_color(colors[curve], f"the colour of curve {curve}"))
        return REGION

    def stroke(self, colors, curve: int) -> str:
        """Outline colour: green (debug) or a darker shade of the fill (clean)."""
        return OUTLINE if self.debug else _darker(self.fill(colors, curve))

    @property
    def text(self) -> str:
        rgba = parse_color(self.background) if self.background else (0, 0, 0, 0)
        return "white" if self.background is None or sum(rgba[:3]) < 1.5 else "black"


def make_style(name: str = "debug", background: str | None = None) -> Style:
    """A :class:`Style` from the command's options (``background`` default per style).

    Raises
    ------
    RenderError
        For an unknown style or a background that is no colour.
    """
    if name not in STYLES:
        raise RenderError(f"style {name!r}: must be one of {', '.join(STYLES)}")
    if background is None:
        return Style(name, BACKGROUND if name == "debug" else CLEAN_BACKGROUND)
    rgba = parse_color(background, "background")
    return Style(name, None if rgba[3] == 0 else _hex(rgba))
