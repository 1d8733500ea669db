"""The page one browser gets (a Bokeh document per session): plant signals, each test's
T/J against its threshold with its validity shaded, the candidates by fault name, the
DTCs of DM1 (and, on request, the memory by UDS 0x19), the bus's health; with a log,
play, pause, seek and speed.

At most every UPDATE_MS, and only once the browser has painted the last update, the
session streams the newest row of the shared ViewState into its one source, which rolls
over at POINTS (the page's memory stays flat), and sets the texts. After each paint the
page sends back the newest frame timestamp it shows, and measures frame to screen
(window.viewLatency and window.viewLatencyOldest, ms). The texts are one Div and the
plots another root: a change of the texts is laid out without the plots."""

from __future__ import annotations

import html
import io
import threading
import time

from bokeh.layouts import column, row
from bokeh.models import Button, ColumnDataSource, CustomJS, Div, LinearAxis, Range1d, Select, Slider, Span
from bokeh.plotting import figure

from bench.view.state import PLANT_SIGNALS, PLANT_SILENT_S, SERIES, ViewState

UPDATE_MS = 100         # a session's update period [ms]
POINTS = 600            # rows the page keeps: 60 s at 10 rows a second
SPEEDS = ["0.5", "1", "2", "5", "10", "20", "50"]
NAN = float("nan")
SERIES_COLUMNS = ("t", "ts", *SERIES)
COLUMNS = (*SERIES_COLUMNS, *(f"{c}{k}" for k in range(1, 9) for c in ("base", "band")))
SHOWN_S = 2.0           # an update the page has not said it painted holds the next this long [s]
# After the next paint: the update's newest frame timestamp back to the server (``shown``),
# and frame to screen [ms] for the newest frame and for the oldest the update brought
# (just after the previous update's newest), kept in window.viewLatency{,Oldest}.
LATENCY_JS = """
const stamps = cb_obj.data.ts;
const ts = stamps[stamps.length - 1];
const before = stamps.length > 1 ? stamps[stamps.length - 2] : ts;
requestAnimationFrame(() => {
    const now = Date.now();
    for (const [name, t] of [["viewLatency", ts], ["viewLatencyOldest", before]]) {
        const xs = window[name] = window[name] || [];
        xs.push(now - t * 1000);
        if (xs.length > 100000) xs.shift();
    }
    shown.text = String(ts);
});
"""


def _table(rows: list[list[str]], head: list[str]) -> str:
    cells = "".join(f"<th>{html.escape(h)}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table class='view'><tr>{cells}</tr>{body}</table>"


STYLE = ("<style>table.view{border-collapse:collapse;font:13px sans-serif}"
         ".boxes{display:flex;flex-wrap:wrap;gap:8px 24px;align-items:flex-start}"
         "table.view td,table.view th{border:1px solid #bbb;padding:2px 6px}"
         ".alarm{color:#c00;font-weight:bold}.ok{color:#080}</style>")


class Page:
    def __init__(self, doc, state: ViewState, player=None, tester=None):
        self.doc, self.state, self.player, self.tester = doc, state, player, tester
        self.seen = 0
        self.source = ColumnDataSource({c: [] for c in COLUMNS})
        self.shown = Div(text="", visible=False)   # the newest frame timestamp painted
        self.shown.on_change("text", self._shown)
        self.source.js_on_change("streaming", CustomJS(code=LATENCY_JS, args={"shown": self.shown}))
        self.sent: float | None = None      # the newest frame timestamp sent, not yet painted
        self.last = 0.0                     # the last update's wall clock [s]
        self.renderers: dict[str, list] = {}      # test k's -> what draws it
        self.system = None
        self.texts = Div(text="", width=1250)      # the state in words, one Div: one layout
        self.memory_div = Div(text="", width=1250)
        speed = self._figure("vehicle speed [km/h] and gear (right axis)", ["w_w"], height=200)
        speed.extra_y_ranges = {"gear": Range1d(-0.5, 12.5)}
        speed.add_layout(LinearAxis(y_range_name="gear", axis_label="gear"), "right")
        speed.step(x="t", y="gear", source=self.source, y_range_name="gear", color=_COLORS[1],
                   line_width=1.2)
        self.tj = self._figure("T / J [-] (threshold: 1)", [f"test{k}_T_over_J" for k in range(1, 9)],
                          height=260, x_range=speed.x_range, legend=True)
        self.tj.add_layout(Span(location=1.0, dimension="width", line_dash="dashed", line_color="black"))
        valid = figure(title="valid (shaded)", height=170, width=800, x_range=speed.x_range,
                       y_range=Range1d(0, 8), tools="xpan,xwheel_zoom,reset")
        for k in range(1, 9):
            self.renderers[k] = self.renderers.get(k, []) + [valid.varea(
                x="t", y1=f"base{k}", y2=f"band{k}", source=self.source, fill_alpha=0.5,
                fill_color=_COLORS[k - 1])]
        controls = []
        if player is not None:
            self.play = Button(label="play", width=80)
            self.play.on_click(self._toggle)
            self.seek = Slider(start=0.0, end=max(player.duration_s, 1.0), value=0.0, step=0.1,
                               title="position [s]", width=600)
            self.seek.on_change("value_throttled", lambda attr, old, new: player.seek(new))
            self.speed = Select(title="speed", value=f"{player.speed:g}", options=SPEEDS, width=90)
            self.speed.on_change("value", lambda attr, old, new: player.set_speed(float(new)))
            controls = [row(self.play, self.speed, self.seek)]
        if tester is not None:
            self.read = Button(label="read the memory (UDS 0x19)", width=240)
            self.read.on_click(self._read_memory)
            controls.append(self.read)
        # roots of their own: a change to one is laid out without the others
        for root in (self.shown, self.texts, *([column(*controls)] if controls else []),
                     column(speed, self.tj, valid), self.memory_div):
            doc.add_root(root)
        doc.title = "truck-bench view"
        doc.add_periodic_callback(self.update, UPDATE_MS)
        self.update()

    def _figure(self, title, names, height, x_range=None, legend=False):
        kw = {"x_range": x_range} if x_range is not None else {}
        f = figure(title=title, height=height, width=800, x_axis_label="time [s]",
                   tools="xpan,xwheel_zoom,reset", **kw)
        for i, name in enumerate(names):
            label = {"legend_label": name.split("_")[0].replace("test", "T")} if legend else {}
            r = f.line(x="t", y=name, source=self.source, line_width=1.2,
                     color=_COLORS[i % len(_COLORS)], **label)
            if name.startswith("test"):
                self.renderers.setdefault(int(name[4:name.index("_")]), []).append(r)
        if legend:
            f.legend.location = "top_left"
            f.legend.orientation = "horizontal"
            f.legend.click_policy = "hide"
        return f

    # -- updates -------------------------------------------------------------------
    def _shown(self, attr, old, new) -> None:
        """The page painted an update: the next goes as soon as UPDATE_MS allows."""
        if self.sent is not None and new and float(new) == self.sent:
            wait_ms = UPDATE_MS - 1000 * (time.monotonic() - self.last)
            self.sent = None
            self.doc.add_timeout_callback(self.update, max(0.0, wait_ms))

    def update(self) -> None:
        """The newest row and the texts, at most every UPDATE_MS and only once the page
        has painted the last update: a browser slower than that gets fewer updates, never
        a queue of them."""
        now = time.monotonic()
        if self.sent is not None and now - self.last < SHOWN_S:
            return
        if now - self.last < 0.9 * UPDATE_MS / 1000:
            return
        self.last = now
        self.state.flush()
        with self.state.lock:
            rows = self.state.series.since(self.seen)[-1:]     # decimated: the newest row
            self.seen = self.state.series.added
        if rows:
            data = {c: [r.get(c, NAN) for r in rows] for c in SERIES_COLUMNS}
            for k in range(1, 9):                   # the validity bands, test k in [k-1, k)
                data[f"base{k}"] = [k - 1.0] * len(rows)
                data[f"band{k}"] = [k - 1 + 0.8 * r.get(f"test{k}_valid", 0.0) for r in rows]
            self.source.stream(data, rollover=POINTS)
            self.sent = rows[-1]["ts"]
        snap = self.state.snapshot(time.time() if self.player is None else None)
        if snap.system and snap.system != self.system:     # only the system's tests shown
            self.system = snap.system
            n = len(self.state.test_names[snap.system])
            for k, renderers in self.renderers.items():
                for r in renderers:
                    r.visible = k <= n
            for item in self.tj.legend.items:      # the legend names only those too
                item.visible = all(r.visible for r in item.renderers)
        self._texts(snap)
        if self.player is not None:
            _set(self.play, "label", "pause" if self.player.playing else "play")
            _set(self.seek, "value", round(self.player.position_s, 1))

    def _texts(self, s) -> None:
        system = f"System {s.system}" if s.system else "no diagnosis system seen yet"
        tick = f"tick {s.tick} ({s.tick * 0.0125:.1f} s)" if s.tick is not None else "no tick yet"
        head = (f"<h2>truck-bench view</h2><b>{html.escape(s.bus)}</b> &middot; "
                f"{system} &middot; {tick} &middot; "
                f"<span data-frames='{s.frames}'>{s.frames}</span> frames")
        rows = [[html.escape(PLANT_SIGNALS[k][0]), f"<span data-signal='{k}'>{v:.4g}</span>",
                 PLANT_SIGNALS[k][1]] for k, v in s.plant.items()]
        plant = _table(rows, ["plant", "value", "unit"])
        names = self.state.test_names.get(s.system, [])
        rows = []
        for k, x in sorted(s.tests.items()):
            name = names[k - 1] if k <= len(names) else f"test{k}"
            alarm = "<span class='alarm'>ALARM</span>" if x["alarm"] else "<span class='ok'>ok</span>"
            rows.append([name, f"<span data-test='{name}' data-tj='{x['T_over_J']:.3f}'>"
                               f"{x['T_over_J']:.3f}</span>",
                         "valid" if x["valid"] else "not valid", alarm])
        tests = _table(rows, ["test", "T / J", "validity", "alarm"])
        if s.candidates is None:
            cand = "no candidates frame yet"
        elif not s.candidates:
            cand = "<span data-candidates=''>no fault (empty set)</span>"
        else:
            cand = (f"<span data-candidates='{' '.join(s.candidates)}'>"
                    + ", ".join(f"<b>{html.escape(c)}</b>" for c in s.candidates) + "</span>")
        rows = [[f"<span data-dtc='{d.code}'>{d.code}</span>", html.escape(d.description),
                 str(d.spn), str(d.fmi), str(d.occurrences), "active (in DM1): testFailed"]
                for d in s.dtcs]
        lamps = ", ".join(f"{k} {'on' if v == 1 else 'off'}" for k, v in s.lamps.items())
        dtcs = (_table(rows, ["DTC", "description", "SPN", "FMI", "occurrences", "status"])
                + f"<div>lamps: {lamps or 'no DM1 yet'}</div>")
        h = s.health
        rows = [[k, f"<span data-health='{k}'>{h[k]}</span>"] for k in h]
        silent = ""
        if s.plant_silent_s is not None:
            lost = " (the ECU's watchdog sees it silent)" if s.plant_silent_s > PLANT_SILENT_S else ""
            silent = (f"<div data-plant-silent='{s.plant_silent_s:.2f}'>plant frames: last "
                      f"{s.plant_silent_s:.2f} s ago{lost}</div>")
        health = (_table(rows, ["refused frames / timeouts (ECU)", "count"]) + silent
                  + f"<div data-bus-load='{s.bus_load:.4f}'>bus load {100 * s.bus_load:.1f} % "
                    f"of {self.state.bitrate // 1000} kbit/s</div>")
        boxes = [plant, tests, f"<h3>candidates</h3>{cand}", f"<h3>DTCs (DM1)</h3>{dtcs}",
                 f"<h3>bus health</h3>{health}"]
        _set(self.texts, "text", STYLE + head + "<div class='boxes'>"
             + "".join(f"<div>{b}</div>" for b in boxes) + "</div>")

    # -- controls ------------------------------------------------------------------
    def _toggle(self) -> None:
        if self.player.playing:
            self.player.pause()
        else:
            self.player.play()

    def _read_memory(self) -> None:
        """The tester's 19 02 and 19 04 through ecu-diag tester's client, off the page's
        thread; its answer, or its one-line error, shows below."""
        self.memory_div.text = "<pre>reading the memory by UDS 0x19 ...</pre>"

        def work():
            out = io.StringIO()
            try:
                self.tester(out)
                text = out.getvalue()
            except ValueError as exc:
                text = f"{out.getvalue()}error: {exc}"
            self.doc.add_next_tick_callback(
                lambda: setattr(self.memory_div, "text", f"<pre>{html.escape(text)}</pre>"))
        threading.Thread(target=work, daemon=True).start()


def _set(model, name: str, value) -> None:
    """A property set only when it changes: an unchanged one costs the page nothing."""
    if getattr(model, name) != value:
        setattr(model, name, value)


_COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f"]
