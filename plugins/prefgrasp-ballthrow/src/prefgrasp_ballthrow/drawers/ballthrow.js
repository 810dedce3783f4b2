// Ball-throwing drawer: landscape, both bases, the goal, the arm's swing (with a magnified inset) and the ball's flight.
(function () {
  "use strict";

  function lerpAt(times, points, t) {
    if (!times.length) return null;
    if (t <= times[0]) return points[0];
    const n = times.length - 1;
    if (t >= times[n]) return points[n];
    let i = 1;
    while (times[i] < t) i++;
    const a = (t - times[i - 1]) / (times[i] - times[i - 1] || 1);
    const p = points[i - 1], q = points[i];
    if (typeof p[0] === "number") return [p[0] + a * (q[0] - p[0]), p[1] + a * (q[1] - p[1])];
    return p.map((pp, k) => [pp[0] + a * (q[k][0] - pp[0]), pp[1] + a * (q[k][1] - pp[1])]);
  }

  function drawArm(ctx, pts, X, Y, width) {
    ctx.lineCap = "round"; ctx.lineJoin = "round";
    ctx.strokeStyle = "#344054"; ctx.lineWidth = width;
    ctx.beginPath();
    pts.forEach((p, i) => (i ? ctx.lineTo(X(p[0]), Y(p[1])) : ctx.moveTo(X(p[0]), Y(p[1]))));
    ctx.stroke();
    ctx.fillStyle = "#f79009";
    for (const p of pts.slice(0, 3)) { ctx.beginPath(); ctx.arc(X(p[0]), Y(p[1]), width * 0.7, 0, 2 * Math.PI); ctx.fill(); }
  }

  function drawBall(ctx, p, X, Y, r) {
    ctx.fillStyle = "#d92d20";
    ctx.beginPath(); ctx.arc(X(p[0]), Y(p[1]), r, 0, 2 * Math.PI); ctx.fill();
  }

  PrefGrasp.registerDrawer("ballthrow", {
    draw(ctx, v) {
      const sc = v.scene, f = v.frames, t = v.t;
      // one scale for both sides: the landscape, widened to every point either ball reaches
      let [x0, x1] = sc.x_view;
      const yLo = sc.floor - 0.4;
      let yHi = 1.6;
      for (const side of v.sides) {
        for (const p of side.ball || []) {
          yHi = Math.max(yHi, p[1] + 0.4); x0 = Math.min(x0, p[0] - 0.6); x1 = Math.max(x1, p[0] + 0.6);
        }
      }
      const s = Math.min(v.width / (x1 - x0), v.height / (yHi - yLo));
      const ox = (v.width - s * (x1 - x0)) / 2, oy = (v.height - s * (yHi - yLo)) / 2;
      const X = (x) => ox + (x - x0) * s, Y = (y) => v.height - oy - (y - yLo) * s;

      const sky = ctx.createLinearGradient(0, 0, 0, v.height);
      sky.addColorStop(0, "#d7e8fb"); sky.addColorStop(1, "#f3f8fe");
      ctx.fillStyle = sky; ctx.fillRect(0, 0, v.width, v.height);

      // goal range (where goals are drawn from)
      ctx.fillStyle = "rgba(47,111,222,0.07)";
      ctx.fillRect(X(sc.goal_range[0]), 0, X(sc.goal_range[1]) - X(sc.goal_range[0]), v.height);

      // ground (flat at the floor beyond the sampled landscape)
      const ground = [[x0, sc.floor], ...sc.ground, [x1, sc.floor]];
      ctx.fillStyle = "#8fbf6a"; ctx.strokeStyle = "#5b8c3a"; ctx.lineWidth = 1.5;
      ctx.beginPath(); ctx.moveTo(X(x0), v.height);
      for (const p of ground) ctx.lineTo(X(p[0]), Y(p[1]));
      ctx.lineTo(X(x1), v.height); ctx.closePath(); ctx.fill();
      ctx.beginPath(); ground.forEach((p, i) => (i ? ctx.lineTo(X(p[0]), Y(p[1])) : ctx.moveTo(X(p[0]), Y(p[1]))));
      ctx.stroke();

      // pedestals of both bases; the throwing one is dark
      sc.bases.forEach((b, k) => {
        ctx.fillStyle = k === f.option ? "#475467" : "#c0c6d0";
        ctx.fillRect(X(b[0] - 0.25), Y(b[1]), 0.5 * s, Y(sc.floor) - Y(b[1]));
      });

      // goal flag
      const g = f.goal;
      ctx.strokeStyle = "#1d2330"; ctx.lineWidth = 1.5;
      ctx.beginPath(); ctx.moveTo(X(g[0]), Y(g[1])); ctx.lineTo(X(g[0]), Y(g[1]) - 22); ctx.stroke();
      ctx.fillStyle = "#12b76a";
      ctx.beginPath(); ctx.moveTo(X(g[0]), Y(g[1]) - 22); ctx.lineTo(X(g[0]) + 13, Y(g[1]) - 17);
      ctx.lineTo(X(g[0]), Y(g[1]) - 12); ctx.closePath(); ctx.fill();

      // arm and ball at time t
      const arm = lerpAt(f.arm_t, f.arm, Math.min(t, f.release_t));
      const flying = t >= f.release_t;
      const ball = flying ? lerpAt(f.ball_t, f.ball, t) : arm[arm.length - 1];
      if (flying) {
        ctx.strokeStyle = "rgba(217,45,32,0.55)"; ctx.lineWidth = 1.5; ctx.setLineDash([4, 4]);
        ctx.beginPath(); ctx.moveTo(X(f.ball[0][0]), Y(f.ball[0][1]));
        for (let i = 1; i < f.ball.length && f.ball_t[i] <= t; i++) ctx.lineTo(X(f.ball[i][0]), Y(f.ball[i][1]));
        ctx.lineTo(X(ball[0]), Y(ball[1])); ctx.stroke(); ctx.setLineDash([]);
      }
      drawArm(ctx, arm, X, Y, 3);
      drawBall(ctx, ball, X, Y, 4);

      // landed: the miss distance
      if (t >= f.duration) {
        ctx.strokeStyle = "#d92d20"; ctx.lineWidth = 2;
        const h = f.hit;
        ctx.beginPath(); ctx.moveTo(X(h[0]) - 5, Y(h[1]) - 5); ctx.lineTo(X(h[0]) + 5, Y(h[1]) + 5);
        ctx.moveTo(X(h[0]) + 5, Y(h[1]) - 5); ctx.lineTo(X(h[0]) - 5, Y(h[1]) + 5); ctx.stroke();
        ctx.fillStyle = "#1d2330"; ctx.font = "12px system-ui, sans-serif"; ctx.textAlign = "center";
        const label = `${f.distance.toFixed(2)} m off`, half = ctx.measureText(label).width / 2 + 4;
        ctx.fillText(label, Math.min(Math.max(X(h[0]), half), v.width - half), Y(h[1]) + 18);
      }

      // magnified inset of the arm (the arm is 0.6 m long, a few pixels at full scale)
      const box = Math.min(130, v.height * 0.45), zoom = box / 1.4;
      const base = sc.bases[f.option];
      const bx = f.option === 0 ? 8 : v.width - box - 8, by = 8;
      const IX = (x) => bx + box / 2 + (x - base[0]) * zoom, IY = (y) => by + box * 0.62 - (y - base[1]) * zoom;
      ctx.fillStyle = "rgba(255,255,255,0.85)"; ctx.strokeStyle = "#98a2b3"; ctx.lineWidth = 1;
      ctx.fillRect(bx, by, box, box); ctx.strokeRect(bx, by, box, box);
      ctx.save(); ctx.beginPath(); ctx.rect(bx, by, box, box); ctx.clip();
      ctx.fillStyle = "#475467"; ctx.fillRect(IX(base[0] - 0.12), IY(base[1]), 0.24 * zoom, box);
      drawArm(ctx, arm, IX, IY, 4);
      if (!flying || Math.hypot(ball[0] - base[0], ball[1] - base[1]) < 0.9) drawBall(ctx, ball, IX, IY, 5);
      ctx.restore();
      ctx.fillStyle = "#667085"; ctx.font = "11px system-ui, sans-serif"; ctx.textAlign = "left";
      ctx.fillText(`${sc.option_names[f.option]} arm ×${Math.round(zoom / s)}`, bx + 4, by + 13);
    },
  });
})();
