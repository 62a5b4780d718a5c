"""Figure layout without matplotlib's measuring passes (the figure modules of capture and match share it)."""

from __future__ import annotations


def fixed_margins(fig, left: float, right: float, bottom: float, top: float, hspace: float = 0.0,
                  wspace: float = 0.0) -> None:
    """Fixed margins in inches (``hspace``/``wspace``: inches between panels). ``tight_layout`` measured every
    text by drawing the figure once more: a third of a match's figure time."""
    w, h = fig.get_size_inches()
    rows, cols = fig.axes[0].get_gridspec().get_geometry() if fig.axes else (1, 1)
    ax_h = (h - bottom - top - hspace * (rows - 1)) / rows
    ax_w = (w - left - right - wspace * (cols - 1)) / cols
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                        hspace=hspace / ax_h, wspace=wspace / ax_w)
