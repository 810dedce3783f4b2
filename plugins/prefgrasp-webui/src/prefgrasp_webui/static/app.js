// prefgrasp web oracle: shows the open question, sends the answer, replays the rollouts with the task's drawer.
// A pairwise question has a left and a right panel; a best-of-k question (k > 2) has k panels, keys 1..k.
// A drawer draws on a 2-D context (draw(ctx, view)) or, with kind "webgl", on the canvas itself (draw(canvas, view)).
// One clock drives every panel (synchronised): play/pause, scrub, slow motion, loop.
// State for tests and styling: <body data-state="loading|question|answered|waiting|closed|error|offline"
// data-question-id data-answered-id data-last-answer data-playing="0|1" data-ready="0|1" data-ignored-keys
// data-undone-id data-answer-to-next-ms>; data-draw-error / data-js-error name a failure.
(function () {
  "use strict";

  const drawers = {};
  window.addEventListener("error", (ev) => { document.body.dataset.jsError = String(ev.message); });
  window.PrefGrasp = {
    registerDrawer(name, drawer) { drawers[name] = drawer; if (question) drawSides(clock.t); },
    drawers,
  };

  const token = new URLSearchParams(location.search).get("token") || "";
  const $ = (id) => document.getElementById(id);
  let question = null;   // the question shown
  let answered = false;  // its answer was accepted
  let shownAt = 0;       // performance.now() when it was shown
  let minViewMs = 300;   // answers earlier than this after showing are ignored (the server says how long)
  let ignored = 0;       // keys ignored because they came too early
  let lastAnswered = null; // the id whose answer undo would withdraw
  let sentAt = null;     // performance.now() when the last answer was sent (for data-answer-to-next-ms)
  let progress = null;
  let pairMarkup = "";   // the page's own two panels, restored for a pairwise question
  let shownK = 2;        // panels on the page
  const clock = { t: 0, playing: false, last: 0, raf: null };

  function setState(state) { document.body.dataset.state = state; }

  function say(text, cls) {
    const el = $("status");
    el.textContent = text;
    el.className = cls || "";
  }

  // `at`: when the person acted (an event's timeStamp, on performance.now()'s clock). A key pressed before this
  // question appeared but handled after it (a page busy drawing) is as early as it was pressed, not as it is handled.
  function ready(at) {
    const t = at === undefined ? performance.now() : at;
    return question && !answered && t - shownAt >= minViewMs;
  }

  function setButtons(on) {
    for (const b of document.querySelectorAll(".compare button[data-choice]")) b.disabled = !on;
    for (const id of ["btn-equal", "btn-skip"]) $(id).disabled = !on;
    for (const id of ["btn-replay", "btn-play", "scrub"]) $(id).disabled = !question;
    $("btn-undo").disabled = lastAnswered === null || document.body.dataset.state === "offline";
  }

  function drawer() { return question ? drawers[question.drawer] || drawers.generic : null; }

  // k panels: the page's own two for a pairwise question, else built here (one canvas, caption, button each)
  function layout(k) {
    if (k === shownK) return;
    const d = drawer();
    for (const c of document.querySelectorAll(".compare canvas")) if (d && d.release) d.release(c);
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

  const assetUrl = (name) => `/api/asset/${encodeURIComponent(name)}?token=${encodeURIComponent(token)}`;

  function drawSides(t) {
    if (!question) return;
    const d = drawer();
    const all = question.sides.map((s) => s.frames);
    question.sides.forEach((side, i) => {
      const canvas = $("canvas-" + i);
      const view = { t, index: i, scene: question.scene, frames: side.frames, sides: all, option: side.option,
                     questionId: question.id, assetUrl, redraw: () => drawSides(clock.t) };
      if (d && d.kind === "webgl") {
        const r = canvas.getBoundingClientRect();
        try { d.draw(canvas, Object.assign(view, { width: r.width, height: r.height })); }
        catch (err) { document.body.dataset.drawError = String(err.message); }
        return;
      }
      const { ctx, width, height } = fitCanvas(canvas);
      ctx.clearRect(0, 0, width, height);
      ctx.save();
      try {
        if (!d) throw new Error("no drawer for " + question.drawer);
        d.draw(ctx, Object.assign(view, { width, height }));
      } catch (err) {
        document.body.dataset.drawError = String(err.message);
        ctx.fillStyle = "#b42318";
        ctx.fillText("cannot draw: " + err.message, 10, 20);
      }
      ctx.restore();
    });
    const total = duration();
    $("scrub").value = String(total > 0 ? Math.round((1000 * t) / total) : 0);
    const phases = question.scene && question.scene.phases;
    let phase = "";
    if (phases) for (const [name, end] of Object.entries(phases)) { if (t <= end + 1e-6) { phase = name; break; } }
    $("time-label").textContent = `${t.toFixed(2)} s / ${total.toFixed(2)} s` + (phase ? ` · ${phase}` : "");
  }

  function duration() {
    return question ? Math.max(0, ...question.sides.map((s) => Number(s.frames.duration) || 0)) : 0;
  }

  function speed() { return Number($("speed").value) * (Number(question && question.playback_speed) || 1); }

  function tick(now) {
    const total = duration();
    clock.t += ((now - clock.last) / 1000) * speed();
    clock.last = now;
    if (clock.t >= total) {
      if ($("loop").checked && total > 0) {
        clock.t = 0;
      } else {
        clock.t = total;
        pause();
      }
    }
    drawSides(clock.t);
    if (clock.playing) clock.raf = requestAnimationFrame(tick);
  }

  function play(fromStart) {
    if (!question) return;
    if (clock.raf) cancelAnimationFrame(clock.raf);
    if (fromStart || clock.t >= duration()) clock.t = 0;
    clock.playing = true;
    clock.last = performance.now();
    document.body.dataset.playing = "1";
    $("btn-play").firstChild.textContent = "Pause ";
    clock.raf = requestAnimationFrame(tick);
  }

  function pause() {
    clock.playing = false;
    if (clock.raf) cancelAnimationFrame(clock.raf);
    clock.raf = null;
    document.body.dataset.playing = "0";
    $("btn-play").firstChild.textContent = "Play ";
  }

  function scrubTo(fraction) {
    pause();
    clock.t = Math.min(Math.max(fraction, 0), 1) * duration();
    drawSides(clock.t);
  }

  function drawCurve() {
    const pts = ((progress && progress.curve) || []).filter((p) => p[1] !== null);
    $("truth").hidden = !(progress && Array.isArray(progress.curve));
    if ($("truth").hidden) return;
    const { ctx, width, height } = fitCanvas($("curve"));
    ctx.clearRect(0, 0, width, height);
    $("curve-hint").textContent = pts.length
      ? "mean true reward of the learning-free evaluations, by learning rollouts (the task's, not the learner's)"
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
  }

  const of = (n, total) => (total === null || total === undefined ? String(n) : `${n} of ${total}`);

  function showProgress(p) {
    if (!p) return;
    progress = p;
    const init = p.phase !== "learning";
    const learnTotal = p.learning_total === null || p.learning_total === undefined ? "" : ` (${p.learning_total} rollouts)`;
    $("p-phase").textContent = init
      ? `Phase: ${p.phase}, ${of(p.init_rollouts, p.init_total)} — the learner asks about these first; learning${learnTotal} starts after them.`
      : `Phase: learning, ${of(p.learning_rollouts, p.learning_total)} rollouts — the learner chooses what to try and what to ask.`;
    $("p-rollouts").textContent =
      `${of(p.init_rollouts, p.init_total)} ${p.init_total === undefined ? "" : "initial"} + ${of(p.learning_rollouts, p.learning_total)} learning`;
    $("p-questions").textContent = `${p.questions} (${p.init_questions} initial, ${p.learning_questions} while learning)`;
    $("p-answered").textContent = String(p.answered);
    $("p-skipped").textContent = String(p.skipped);
    $("p-equal").textContent = String(p.equal);
    $("p-withdrawn").textContent = String(p.withdrawn || 0);
    drawCurve();
  }

  function showLearned(l) {
    const list = $("learned");
    list.textContent = "";
    if (!l || !l.ranking || !l.ranking.length) {
      $("learned-hint").textContent = "nothing learned yet: the ranking appears with the first stored rollouts";
      return;
    }
    for (const row of l.ranking) {
      const li = document.createElement("li");
      li.textContent = `${(row.caption || [])[0] || "rollout " + row.rollout} — learned reward ${row.estimate.toPrecision(2)}`;
      list.appendChild(li);
    }
    const best = Object.entries(l.best_by_context || {});
    if (best.length) {
      const li = document.createElement("li");
      li.className = "best";
      li.textContent = "best so far: " + best.map(([k, row]) => `${k} → rollout ${row.rollout}`).join("; ");
      list.appendChild(li);
    }
    $("learned-hint").textContent =
      `the learner's own ranking of the ${l.stored} rollouts it has seen, by the reward it learned from your answers`;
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
    shownAt = performance.now();
    if (sentAt !== null) document.body.dataset.answerToNextMs = String(Math.round(shownAt - sentAt));
    sentAt = null;
    document.body.dataset.questionId = String(q.id);
    document.body.dataset.ready = "0";
    $("question-text").textContent = q.question || "Which rollout is better?";
    $("question-meta").textContent = `question ${q.id}` +
      (q.reask_of !== null && q.reask_of !== undefined ? ` · asked again: you withdrew your answer to question ${q.reask_of}` : "") +
      (q.info_gain !== null && q.info_gain !== undefined ? ` · expected information gain ${q.info_gain.toFixed(3)} nats` : "");
    q.sides.forEach((side, i) => { caption($("caption-" + i), side.caption); $("side-" + i).classList.remove("chosen"); });
    setState("question");
    setButtons(false);
    const k = q.sides.length;
    say(k === 2 ? "Watch both, then choose: 1/← left, 2/→ right, e equal, s skip, r replay, u undo the last answer."
                : `Watch all ${k}, then pick the best: 1…${k}, e all equally good, s skip, r replay.`);
    setTimeout(() => {
      if (question === q && !answered) { document.body.dataset.ready = "1"; setButtons(true); }
    }, minViewMs + 5);
    play(true);
  }

  function offline(text) {
    setState("offline");
    document.body.dataset.ready = "0";
    setButtons(false);
    say(text, "warn");
  }

  async function poll() {
    let failures = 0;
    for (;;) {
      const after = question ? `&after=${question.id}` : "";
      const t0 = performance.now();
      let data;
      try {
        const res = await fetch(`/api/question?token=${encodeURIComponent(token)}&wait=20${after}`, { cache: "no-store" });
        if (res.status === 403) {
          setState("error"); setButtons(false);
          say("Access token refused: open the URL the run printed (also in RUN_DIR/webui.url).", "warn");
          return;
        }
        data = await res.json();
      } catch (err) {
        failures += 1;
        offline("Lost the connection to the run — it may have stopped. `prefgrasp resume` continues it; this page " +
                "reconnects by itself (retrying every 2 s).");
        await new Promise((r) => setTimeout(r, 2000));
        continue;
      }
      const wasOffline = failures > 0 || document.body.dataset.state === "offline";
      failures = 0;
      if (typeof data.min_view_s === "number") minViewMs = 1000 * data.min_view_s;
      lastAnswered = data.last_answered === undefined ? null : data.last_answered;
      showProgress(data.progress);
      showLearned(data.learned);
      if (data.status === "closed" && data.progress && data.progress.finished) {
        setState("closed"); lastAnswered = null; setButtons(false);
        say("The run has finished; this page can be closed.", "ok");
        return;
      }
      if (data.status === "closed") { // stopped (Ctrl-C): a resumed run serves here again, with the same token
        failures += 1;
        offline("The run has stopped. `prefgrasp resume RUN_DIR` continues it; this page reconnects by itself.");
        await new Promise((r) => setTimeout(r, 2000));
        continue;
      }
      if (data.status === "question" && (!question || data.question.id !== question.id || wasOffline)) {
        show(data.question);
        if (wasOffline) say("Reconnected to the run. " + $("status").textContent);
      } else if (data.status === "waiting" && (answered || !question || wasOffline)) {
        setState("waiting");
        setButtons(false);
        say(question ? "Answer recorded. The learner is working on the next rollout…" : "Waiting for the first question…");
      } else {
        setButtons(ready());
      }
      // a long poll answered at once (the server was busy): do not spin
      if (performance.now() - t0 < 200 && data.status !== "question") await new Promise((r) => setTimeout(r, 1000));
    }
  }

  async function post(path, body) {
    const res = await fetch(path, {
      method: "POST", headers: { "Content-Type": "application/json", "X-PrefGrasp-Token": token },
      body: JSON.stringify(body),
    });
    return [res, await res.json()];
  }

  async function send(choice, at) {
    if (!question || answered) return;
    if (!ready(at)) {
      ignored += 1;
      document.body.dataset.ignoredKeys = String(ignored);
      say("Ignored: that came before or less than 0.3 s after this question appeared (meant for the last one?). Watch, then choose.", "warn");
      return;
    }
    // the panel that was chosen (left = 0, right = 1, or its position for k > 2), or null for equal / skip
    const pos = choice === "left" ? 0 : choice === "right" ? 1 : /^[0-9]+$/.test(choice) ? Number(choice) : null;
    if (pos !== null && pos >= question.sides.length) return;
    const value = pos === null ? choice : question.sides[pos].role;
    const q = question;
    answered = true;
    sentAt = performance.now();
    setButtons(false);
    let res, data;
    try {
      [res, data] = await post("/api/answer", { id: q.id, answer: value });
    } catch (err) {
      answered = false; setButtons(true);
      say("Could not send the answer (connection lost); try again.", "warn");
      return;
    }
    if (res.ok) {
      document.body.dataset.lastAnswer = String(value);
      document.body.dataset.answeredId = String(q.id);
      lastAnswered = q.id;
      if (pos !== null) $("side-" + pos).classList.add("chosen");
      if (question === q) setState("answered");
      setButtons(false);
      const said = pos !== null && q.sides.length > 2 ? `${pos + 1} is the best` : choice;
      say(res.status === 200
        ? `Answer “${said}” to question ${q.id} saved. The learner is working on the next rollout…`
        : `Answer “${said}” sent; the run has not confirmed saving it yet.`, "ok");
    } else if (res.status === 409 && data.status === "too early") {
      answered = false; setButtons(true);
      say(data.message, "warn");
    } else if (res.status === 409) {
      setState("answered");
      say(`${data.message}`, "warn");
    } else {
      answered = false; setButtons(true);
      say(`Answer refused: ${data.error || res.status}`, "warn");
    }
  }

  async function undo() {
    if (lastAnswered === null) return;
    const id = lastAnswered;
    let res, data;
    try {
      [res, data] = await post("/api/undo", { id });
    } catch (err) {
      say("Could not send the undo (connection lost); try again.", "warn");
      return;
    }
    if (res.ok) {
      lastAnswered = null;
      document.body.dataset.undoneId = String(id);
      setButtons(ready());
      say(`Your answer to question ${id} is withdrawn; the learner drops it and shows those rollouts again ` +
          (question && question.id !== id && !answered ? "after this question." : "next."), "ok");
    } else {
      say(data.message || data.error || `undo refused (${res.status})`, "warn");
    }
  }

  function onKey(ev) {
    if (ev.ctrlKey || ev.metaKey || ev.altKey || ev.repeat) return;
    if (ev.target && ev.target.tagName === "SELECT") return;
    const key = ev.key.length === 1 ? ev.key.toLowerCase() : ev.key;
    const k = question ? question.sides.length : 2;
    let action = { e: "equal", s: "skip", r: "replay", u: "undo", " ": "pause" }[key];
    if (!action && k === 2) action = { ArrowLeft: "left", "1": "left", ArrowRight: "right", "2": "right" }[key];
    if (!action && k > 2 && /^[1-9]$/.test(key) && Number(key) <= k) action = String(Number(key) - 1);
    if (!action) return;
    ev.preventDefault();
    if (action === "replay") play(true);
    else if (action === "pause") (clock.playing ? pause() : play(false));
    else if (action === "undo") undo();
    else send(action, ev.timeStamp);
  }

  document.addEventListener("DOMContentLoaded", () => {
    const compare = document.querySelector(".compare");
    pairMarkup = compare.innerHTML;
    compare.addEventListener("click", (ev) => {
      const btn = ev.target.closest("button[data-choice]");
      if (btn && !btn.disabled) send(btn.dataset.choice, ev.timeStamp);
    });
    $("btn-equal").addEventListener("click", (ev) => send("equal", ev.timeStamp));
    $("btn-skip").addEventListener("click", (ev) => send("skip", ev.timeStamp));
    $("btn-replay").addEventListener("click", () => play(true));
    $("btn-undo").addEventListener("click", undo);
    $("btn-play").addEventListener("click", () => (clock.playing ? pause() : play(false)));
    $("scrub").addEventListener("input", (ev) => scrubTo(Number(ev.target.value) / 1000));
    for (const id of ["speed", "loop", "scrub"]) $(id).addEventListener("change", (ev) => ev.target.blur()); // keys answer again
    document.addEventListener("keydown", onKey);
    window.addEventListener("resize", () => { drawCurve(); if (question) drawSides(clock.t); });
    if (!token) { setState("error"); say("This URL has no access token: open the URL the run printed.", "warn"); return; }
    poll();
  });
})();
