// prefgrasp web oracle: shows the open question, sends the answer, animates the rollouts with the task's drawer.
// A pairwise question has a left and a right panel; a best-of-k question (k > 2) has k panels, keys 1..k.
// State for tests and styling: <body data-state="loading|question|answered|waiting|closed|error" data-question-id
// data-answered-id data-last-answer data-playing="0|1">; data-draw-error / data-js-error name a failure.
(function () {
  "use strict";

  const drawers = {};
  window.addEventListener("error", (ev) => { document.body.dataset.jsError = String(ev.message); });
  window.PrefGrasp = {
    registerDrawer(name, drawer) { drawers[name] = drawer; },
  };

  const token = new URLSearchParams(location.search).get("token") || "";
  const $ = (id) => document.getElementById(id);
  let question = null;   // the question shown
  let answered = false;  // its answer was accepted
  let anim = null;
  let animT0 = 0;
  let progress = null;
  let pairMarkup = "";   // the page's own two panels, restored for a pairwise question
  let shownK = 2;        // panels on the page

  function setState(state) { document.body.dataset.state = state; }

  function say(text, cls) {
    const el = $("status");
    el.textContent = text;
    el.className = cls || "";
  }

  function setButtons(on) {
    for (const b of document.querySelectorAll(".compare button[data-choice]")) b.disabled = !on;
    for (const id of ["btn-equal", "btn-skip"]) $(id).disabled = !on;
    $("btn-replay").disabled = !question;
  }

  // k panels: the page's own two for a pairwise question, else built here (one canvas, caption, button each)
  function layout(k) {
    if (k === shownK) return;
    const compare = document.querySelector(".compare");
    compare.style.setProperty("--k", String(k));
    shownK = k;
    if (k === 2) { compare.innerHTML = pairMarkup; return; }
    compare.textContent = "";
    for (let i = 0; i < k; i++) {
      const fig = document.createElement("figure");
      fig.className = "side"; fig.id = "side-" + i;
      const canvas = document.createElement("canvas");
      canvas.id = "canvas-" + i; canvas.setAttribute("aria-label", "rollout " + (i + 1));
      const cap = document.createElement("figcaption");
      cap.id = "caption-" + i;
      const btn = document.createElement("button");
      btn.id = "btn-choose-" + i; btn.className = "choice"; btn.disabled = true; btn.dataset.choice = String(i);
      btn.append(`${i + 1} is the best `);
      const kbd = document.createElement("kbd");
      kbd.textContent = String(i + 1);
      btn.appendChild(kbd);
      fig.append(canvas, cap, btn);
      compare.appendChild(fig);
    }
  }

  // ------------------------------------------------------------------------------------------ drawing --
  function fitCanvas(canvas) {
    const r = canvas.getBoundingClientRect();
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(r.width * dpr)), h = Math.max(1, Math.round(r.height * dpr));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    const ctx = canvas.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    return { ctx, width: r.width, height: r.height };
  }

  function drawSides(t) {
    if (!question) return;
    const drawer = drawers[question.drawer] || drawers.generic;
    const all = question.sides.map((s) => s.frames);
    question.sides.forEach((side, i) => {
      const { ctx, width, height } = fitCanvas($("canvas-" + i));
      ctx.clearRect(0, 0, width, height);
      ctx.save();
      try {
        if (!drawer) throw new Error("no drawer for " + question.drawer);
        drawer.draw(ctx, { width, height, t, index: i, scene: question.scene, frames: side.frames, sides: all,
                           option: side.option });
      } catch (err) {
        document.body.dataset.drawError = String(err.message);
        ctx.fillStyle = "#b42318";
        ctx.fillText("cannot draw: " + err.message, 10, 20);
      }
      ctx.restore();
    });
  }

  function duration() {
    return Math.max(0, ...question.sides.map((s) => Number(s.frames.duration) || 0));
  }

  function play() {
    if (!question) return;
    if (anim) cancelAnimationFrame(anim);
    const speed = Number(question.playback_speed) || 1;
    const total = duration();
    animT0 = performance.now();
    document.body.dataset.playing = "1";
    const frame = (now) => {
      const t = Math.min(((now - animT0) / 1000) * speed, total);
      drawSides(t);
      if (t < total) {
        anim = requestAnimationFrame(frame);
      } else {
        anim = null;
        document.body.dataset.playing = "0";
      }
    };
    anim = requestAnimationFrame(frame);
  }

  function drawCurve() {
    const { ctx, width, height } = fitCanvas($("curve"));
    ctx.clearRect(0, 0, width, height);
    const pts = ((progress && progress.curve) || []).filter((p) => p[1] !== null);
    $("curve-hint").textContent = pts.length
      ? "mean reward of the learning-free evaluations, by learning rollouts"
      : "no evaluation with a reward yet";
    if (!pts.length) return;
    const xs = pts.map((p) => p[0]), ys = pts.map((p) => p[1]);
    let x0 = Math.min(...xs), x1 = Math.max(...xs), y0 = Math.min(...ys), y1 = Math.max(...ys);
    if (x1 === x0) x1 = x0 + 1;
    if (y1 - y0 < 1e-9) { y0 -= 0.5; y1 += 0.5; }
    const L = 38, R = 8, T = 8, B = 20;
    const X = (x) => L + ((x - x0) / (x1 - x0)) * (width - L - R);
    const Y = (y) => height - B - ((y - y0) / (y1 - y0)) * (height - T - B);
    ctx.strokeStyle = "#cfd4dc"; ctx.lineWidth = 1;
    ctx.beginPath(); ctx.moveTo(L, T); ctx.lineTo(L, height - B); ctx.lineTo(width - R, height - B); ctx.stroke();
    ctx.fillStyle = "#667085"; ctx.font = "11px system-ui, sans-serif";
    ctx.textAlign = "right"; ctx.fillText(y1.toFixed(2), L - 4, T + 8); ctx.fillText(y0.toFixed(2), L - 4, height - B);
    ctx.textAlign = "center"; ctx.fillText(String(x0), L, height - 5); ctx.fillText(String(x1), width - R - 6, height - 5);
    ctx.strokeStyle = "#2f6fde"; ctx.lineWidth = 2; ctx.beginPath();
    pts.forEach((p, i) => (i ? ctx.lineTo(X(p[0]), Y(p[1])) : ctx.moveTo(X(p[0]), Y(p[1]))));
    ctx.stroke();
    ctx.fillStyle = "#2f6fde";
    for (const p of pts) { ctx.beginPath(); ctx.arc(X(p[0]), Y(p[1]), 2.5, 0, 2 * Math.PI); ctx.fill(); }
  }

  function showProgress(p) {
    if (!p) return;
    progress = p;
    $("p-rollouts").textContent = `${p.init_rollouts} + ${p.learning_rollouts}`;
    $("p-questions").textContent =
      p.learning_questions === undefined ? String(p.questions) : `${p.init_questions} + ${p.learning_questions}`;
    $("p-answered").textContent = String(p.answered);
    $("p-skipped").textContent = String(p.skipped);
    $("p-equal").textContent = String(p.equal);
    drawCurve();
  }

  // ------------------------------------------------------------------------------------------ questions --
  function caption(el, lines) {
    el.textContent = "";
    (lines || []).forEach((line, i) => {
      const div = document.createElement("div");
      div.textContent = line;
      if (i === 0) div.className = "lead";
      el.appendChild(div);
    });
  }

  function show(q) {
    layout(q.sides.length);
    question = q;
    answered = false;
    document.body.dataset.questionId = String(q.id);
    $("question-text").textContent = q.question || "Which rollout is better?";
    $("question-meta").textContent = `question ${q.id}` +
      (q.info_gain !== null && q.info_gain !== undefined ? ` · expected information gain ${q.info_gain.toFixed(3)} nats` : "");
    q.sides.forEach((side, i) => { caption($("caption-" + i), side.caption); $("side-" + i).classList.remove("chosen"); });
    setState("question");
    setButtons(true);
    const k = q.sides.length;
    say(k === 2 ? "Watch both, then choose: 1/← left, 2/→ right, e equal, s skip, r replay."
                : `Watch all ${k}, then pick the best: 1…${k}, e all equally good, s skip, r replay.`);
    play();
  }

  async function poll() {
    for (;;) {
      const after = question ? `&after=${question.id}` : "";
      let data;
      try {
        const res = await fetch(`/api/question?token=${encodeURIComponent(token)}&wait=20${after}`, { cache: "no-store" });
        if (res.status === 403) {
          setState("error");
          say("Access token refused: open the URL the run printed (also in RUN_DIR/webui.url).", "warn");
          return;
        }
        data = await res.json();
      } catch (err) {
        setState("error");
        say("Lost the connection to the run — it may have ended. Retrying…", "warn");
        await new Promise((r) => setTimeout(r, 2000));
        continue;
      }
      showProgress(data.progress);
      if (data.status === "closed") {
        setState("closed"); setButtons(false);
        say("The run has finished or stopped; this page can be closed.", "ok");
        return;
      }
      if (data.status === "question" && (!question || data.question.id !== question.id)) {
        show(data.question);
      } else if (data.status === "waiting" && (answered || !question)) {
        setState("waiting");
        say(question ? "Answer recorded. The learner is working on the next rollout…" : "Waiting for the first question…");
      } else if (document.body.dataset.state === "error") {
        setState(answered ? "answered" : "question");
        say("Reconnected.");
      }
    }
  }

  async function send(choice) {
    if (!question || answered) return;
    // the panel that was chosen (left = 0, right = 1, or its position for k > 2), or null for equal / skip
    const pos = choice === "left" ? 0 : choice === "right" ? 1 : /^[0-9]+$/.test(choice) ? Number(choice) : null;
    if (pos !== null && pos >= question.sides.length) return;
    const value = pos === null ? choice : question.sides[pos].role;
    answered = true;
    setButtons(false);
    let res, data;
    try {
      res = await fetch(`/api/answer`, {
        method: "POST", headers: { "Content-Type": "application/json" },
        body: JSON.stringify({ token, id: question.id, answer: value }),
      });
      data = await res.json();
    } catch (err) {
      answered = false; setButtons(true);
      say("Could not send the answer (connection lost); try again.", "warn");
      return;
    }
    if (res.ok) {
      document.body.dataset.lastAnswer = String(value);
      document.body.dataset.answeredId = String(question.id);
      if (pos !== null) $("side-" + pos).classList.add("chosen");
      setState("answered");
      const said = pos !== null && question.sides.length > 2 ? `${pos + 1} is the best` : choice;
      say(`Answer “${said}” recorded. The learner is working on the next rollout…`, "ok");
    } else if (res.status === 409) {
      setState("answered");
      say(`${data.message}`, "warn");
    } else {
      answered = false; setButtons(true);
      say(`Answer refused: ${data.error || res.status}`, "warn");
    }
  }

  function onKey(ev) {
    if (ev.ctrlKey || ev.metaKey || ev.altKey || ev.repeat) return;
    const key = ev.key.length === 1 ? ev.key.toLowerCase() : ev.key;
    const k = question ? question.sides.length : 2;
    let action = { e: "equal", s: "skip", r: "replay" }[key];
    if (!action && k === 2) action = { ArrowLeft: "left", "1": "left", ArrowRight: "right", "2": "right" }[key];
    if (!action && k > 2 && /^[1-9]$/.test(key) && Number(key) <= k) action = String(Number(key) - 1);
    if (!action) return;
    ev.preventDefault();
    if (action === "replay") play(); else send(action);
  }

  document.addEventListener("DOMContentLoaded", () => {
    const compare = document.querySelector(".compare");
    pairMarkup = compare.innerHTML;
    compare.addEventListener("click", (ev) => {
      const btn = ev.target.closest("button[data-choice]");
      if (btn && !btn.disabled) send(btn.dataset.choice);
    });
    $("btn-equal").addEventListener("click", () => send("equal"));
    $("btn-skip").addEventListener("click", () => send("skip"));
    $("btn-replay").addEventListener("click", play);
    document.addEventListener("keydown", onKey);
    window.addEventListener("resize", () => { drawCurve(); if (!anim && question) drawSides(duration()); });
    if (!token) { setState("error"); say("This URL has no access token: open the URL the run printed.", "warn"); return; }
    poll();
  });
})();
