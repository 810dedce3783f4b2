// Generic drawer: outcome features as bars on a scale shared by both sides, and the rollout's 2-D path if it has one.
PrefGrasp.registerDrawer("generic", {
  draw(ctx, v) {
    const f = v.frames;
    const names = f.outcome_names || [];
    const values = f.outcome || [];
    const hasPath = Array.isArray(f.path) && f.path.length > 1;
    const top = hasPath ? v.height * 0.55 : 10;
    if (hasPath) {
      const pts = v.sides.flatMap((s) => (Array.isArray(s.path) ? s.path : []));
      let x0 = Math.min(...pts.map((p) => p[0])), x1 = Math.max(...pts.map((p) => p[0]));
      let y0 = Math.min(...pts.map((p) => p[1])), y1 = Math.max(...pts.map((p) => p[1]));
      const pad = 10, s = Math.min((v.width - 2 * pad) / Math.max(x1 - x0, 1e-9), (top - 2 * pad) / Math.max(y1 - y0, 1e-9));
      const X = (x) => pad + (x - x0) * s, Y = (y) => top - pad - (y - y0) * s;
      const n = f.duration > 0 ? Math.max(2, Math.ceil((v.t / f.duration) * f.path.length)) : f.path.length;
      ctx.strokeStyle = "#2f6fde"; ctx.lineWidth = 2; ctx.beginPath();
      f.path.slice(0, n).forEach((p, i) => (i ? ctx.lineTo(X(p[0]), Y(p[1])) : ctx.moveTo(X(p[0]), Y(p[1]))));
      ctx.stroke();
    }
    const rowH = Math.min(34, (v.height - top - 10) / Math.max(values.length, 1));
    ctx.font = "13px system-ui, sans-serif";
    values.forEach((val, j) => {
      const scale = Math.max(1e-12, ...v.sides.map((s) => Math.abs((s.outcome || [])[j] || 0)));
      const y = top + j * rowH;
      const w = ((v.width - 150) * Math.abs(val || 0)) / scale;
      ctx.fillStyle = "#667085"; ctx.textAlign = "left";
      ctx.fillText(names[j] || `o${j}`, 8, y + rowH * 0.6);
      ctx.fillStyle = (val || 0) >= 0 ? "#2f6fde" : "#b54708";
      ctx.fillRect(90, y + rowH * 0.2, w, rowH * 0.55);
      ctx.fillStyle = "#1d2330";
      ctx.fillText(val === null ? "n/a" : Number(val).toPrecision(3), 94 + w, y + rowH * 0.6);
    });
  },
});
