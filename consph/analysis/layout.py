"""A figure's layout checked (issue 31, item 8): every text inside the figure, no two tick labels of an axis on
top of each other.  tests/infra/test_figures.py runs it on every picture a run or a sweep draws."""


def _drawn_ticklabels(axis):
    """The tick labels ``axis`` draws: visible, non-empty, of ticks inside its view interval."""
    lo, hi = sorted(axis.get_view_interval())
    tol = 1e-9 * max(abs(lo), abs(hi), 1e-300)
    out = []
    for tick in axis.get_major_ticks() + axis.get_minor_ticks():
        loc = tick.get_loc()
        if loc is None or not (lo - tol <= loc <= hi + tol):
            continue
        out += [t for t in (tick.label1, tick.label2) if t.get_visible() and t.get_text().strip()]
    return out


def problems(fig):
    """Descriptions of the layout faults of ``fig`` (a matplotlib Figure): texts cut by the figure's edge (titles,
    axis and tick labels, legends, colour-bar labels) and overlapping tick labels; [] when there are none."""
    import matplotlib.text
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    fb = fig.bbox
    ticks, all_ticks = [], set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                all_ticks |= {id(tick.label1), id(tick.label2)}
            if ax.get_visible():
                ticks.append(_drawn_ticklabels(axis))
    texts = [t for t in fig.findobj(matplotlib.text.Text) if id(t) not in all_ticks and t.get_visible() and
             t.get_text().strip() and (t.axes is None or t.axes.get_visible())] + [t for ts in ticks for t in ts]
    out = []
    for t in texts:
        b = t.get_window_extent(r)
        if b.x0 < fb.x0 - 1 or b.x1 > fb.x1 + 1 or b.y0 < fb.y0 - 1 or b.y1 > fb.y1 + 1:
            out.append(f"cut by the figure's edge: {t.get_text()!r}")
    for labels in ticks:
        boxes = [t.get_window_extent(r) for t in labels]
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                if boxes[i].overlaps(boxes[j]):
                    out.append(f"tick labels overlap: {labels[i].get_text()!r} and {labels[j].get_text()!r}")
    return out
