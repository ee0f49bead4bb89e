// Small line charts on a <canvas>: no library. A chart has series of [t, value] and a cursor.

/** Size a canvas's backing store to its CSS size at the device's pixel ratio; its CSS size (px) and the ratio. */
export function fitCanvas(c) {
  const dpr = window.devicePixelRatio || 1;
  const w = c.clientWidth, h = c.clientHeight;
  if (c.width !== Math.round(w * dpr) || c.height !== Math.round(h * dpr)) {
    c.width = Math.round(w * dpr);
    c.height = Math.round(h * dpr);
  }
  return { dpr, w, h };
}

export class Chart {
  constructor(canvas, title, lines) {
    this.canvas = canvas;
    this.title = title;
    this.lines = lines; // [{key, label, colour}]
  }

  draw(series, cursorT, tMax) {
    const c = this.canvas;
    const { dpr, w, h } = fitCanvas(c);
    const g = c.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    const pad = { l: 34, r: 6, t: 16, b: 14 };
    g.fillStyle = "#aab2bc";
    g.font = "11px system-ui, sans-serif";
    g.fillText(this.title, pad.l, 11);
    const ts = (series && series.t_s) || [];
    if (!ts.length) return;
    const xMax = Math.max(tMax || ts[ts.length - 1], 1);
    let yMax = 0;
    for (const line of this.lines) for (const v of series[line.key] || []) if (v != null && v > yMax) yMax = v;
    yMax = yMax > 0 ? yMax * 1.1 : 1;
    const X = (t) => pad.l + (t / xMax) * (w - pad.l - pad.r);
    const Y = (v) => h - pad.b - (v / yMax) * (h - pad.t - pad.b);
    g.strokeStyle = "#39414b";
    g.beginPath();
    g.moveTo(pad.l, pad.t);
    g.lineTo(pad.l, h - pad.b);
    g.lineTo(w - pad.r, h - pad.b);
    g.stroke();
    g.fillStyle = "#8a939e";
    g.fillText(fmt(yMax), 2, pad.t + 8);
    g.fillText("0", 2, h - pad.b);
    g.fillText(`${Math.round(xMax)} s`, w - pad.r - 34, h - 2);
    let lx = pad.l + 4 + g.measureText(this.title).width + 8;
    for (const line of this.lines) {
      const vals = series[line.key] || [];
      g.strokeStyle = line.colour;
      g.lineWidth = 1.5;
      g.beginPath();
      let started = false;
      for (let i = 0; i < ts.length; i++) {
        const v = vals[i];
        if (v == null) continue;
        if (!started) { g.moveTo(X(ts[i]), Y(v)); started = true; } else g.lineTo(X(ts[i]), Y(v));
      }
      g.stroke();
      g.fillStyle = line.colour;
      g.fillText(line.label, lx, 11);
      lx += g.measureText(line.label).width + 8;
    }
    if (cursorT != null) {
      g.strokeStyle = "#ffffff80";
      g.lineWidth = 1;
      g.beginPath();
      g.moveTo(X(cursorT), pad.t);
      g.lineTo(X(cursorT), h - pad.b);
      g.stroke();
    }
  }
}

function fmt(v) {
  return v >= 100 ? v.toFixed(0) : v >= 10 ? v.toFixed(1) : v.toFixed(2);
}
