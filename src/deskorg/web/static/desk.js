// The desk page: drag the scene's objects from the tray onto a top-down desk.
// Positions are in the desk frame (metres, origin at the desk centre, x east, y away from the participant);
// the rules below mirror deskorg/web/rules.py, which the server applies again on submit.
// The desk is drawn at the largest scale that fits the window (width and height), so the desk, the tray and
// Save are all in view; positions stay in metres whatever the scale.  Keyboard: Tab to an object, Enter or
// Space picks it up (from the tray onto the desk), arrows move it (Shift: 5 cm), R turns it, Enter or Space
// puts it down, Escape cancels.  A locked desk (saved and final) is shown, never changed.
"use strict";

(function () {
  const data = JSON.parse(document.getElementById("scene-data").textContent);
  const csrf = document.getElementById("csrf").value;
  const deskEl = document.getElementById("desk");
  const trayEl = document.getElementById("tray");
  const msgEl = document.getElementById("message");
  const submitBtn = document.getElementById("submit-scene");
  const areaEl = deskEl.parentElement;
  const appEl = document.getElementById("desk-app");
  const locked = !!data.locked;
  const W = data.desk.width, D = data.desk.depth;
  const EPS = 1e-9;
  const draftKey = "deskorg-draft:" + data.submit;
  // Slots (fractions of the container's half-extent) for tools standing in a container, as in deskorg.simulate.
  const SLOTS = [[-0.45, -0.45], [0.45, 0.45], [-0.45, 0.45], [0.45, -0.45], [0, 0]];

  const objs = {};   // id -> object description from the server
  const state = {};  // id -> {x, y, in} when placed on the desk
  const els = {};    // id -> element
  let scale = 1;     // pixels per metre

  data.objects.forEach(function (o) { objs[o.id] = o; });

  function dims(id) {
    const o = objs[id];
    if (state[id] && state[id].in) return [o.upright[0], o.upright[1]];
    if (state[id] && state[id].rot === 90) return [o.d, o.w];
    return [o.w, o.d];
  }

  // The largest scale at which the whole desk (and the "you sit here" line under it) fits in the window.
  function layoutDesk() {
    const border = deskEl.offsetWidth - deskEl.clientWidth || 6;
    const availW = Math.min(areaEl.clientWidth - border - 2, 1100);
    const top = areaEl.getBoundingClientRect().top + window.scrollY;
    const availH = window.innerHeight - top - border - 34;
    const s = Math.min(availW / W, availH / D);
    scale = Math.max(s, 240 / W);  // never so small that objects cannot be handled (the page scrolls instead)
    deskEl.style.width = Math.round(W * scale) + "px";
    deskEl.style.height = Math.round(D * scale) + "px";
  }

  function makeEl(o) {
    const el = document.createElement("div");
    el.className = "obj color-" + (o.color || "other") + " shape-" + (o.shape || "other");
    if (o.container) el.classList.add("container");
    el.dataset.id = o.id;
    el.title = o.name;
    el.setAttribute("aria-label", o.name);
    const label = document.createElement("span");
    label.className = "label";
    label.textContent = o.name;  // textContent: names are never parsed as HTML
    el.appendChild(label);
    el.tabIndex = 0;
    el.setAttribute("role", "button");
    if (!locked) {
      el.addEventListener("pointerdown", startDrag);
      el.addEventListener("keydown", onKey);
    } else {
      el.setAttribute("aria-disabled", "true");
    }
    return el;
  }

  function draw(id) {
    if (drag && drag.id === id) return;  // the pointer owns it until it is dropped
    const el = els[id];
    const wd = dims(id);
    el.style.width = Math.max(2, wd[0] * scale) + "px";
    el.style.height = Math.max(2, wd[1] * scale) + "px";
    el.classList.toggle("inside", !!(state[id] && state[id].in));
    if (state[id]) {
      if (el.parentElement !== deskEl) deskEl.appendChild(el);
      el.style.position = "absolute";
      el.style.left = ((state[id].x - wd[0] / 2 + W / 2) * scale) + "px";
      el.style.top = ((D / 2 - state[id].y - wd[1] / 2) * scale) + "px";
    } else {
      if (el.parentElement !== trayEl) trayEl.appendChild(el);
      el.style.position = "relative";
      el.style.left = "";
      el.style.top = "";
    }
  }

  function drawAll() {
    data.objects.forEach(function (o) { draw(o.id); });
    check();
  }

  function box(id) {
    const s = state[id], wd = dims(id);
    return [s.x - wd[0] / 2, s.y - wd[1] / 2, s.x + wd[0] / 2, s.y + wd[1] / 2];
  }

  function overlap(a, b) {
    const w = Math.min(a[2], b[2]) - Math.max(a[0], b[0]);
    const d = Math.min(a[3], b[3]) - Math.max(a[1], b[1]);
    return w > 0 && d > 0 ? w * d : 0;
  }

  // The same rules as the server; returns {id: [problems]} and the list of messages.
  function problems() {
    const bad = {}, msgs = [];
    function flag(id, m) { (bad[id] = bad[id] || []).push(m); msgs.push(m); }
    const ids = Object.keys(state);
    ids.forEach(function (id) {
      const b = box(id), name = objs[id].name;
      if (b[0] < -W / 2 - EPS || b[2] > W / 2 + EPS || b[1] < -D / 2 - EPS || b[3] > D / 2 + EPS)
        flag(id, name + " is partly off the desk");
      if ((b[0] < -EPS && b[2] > EPS) || (b[1] < -EPS && b[3] > EPS))
        flag(id, name + " crosses a quadrant line; put it wholly inside one quadrant");
    });
    for (let i = 0; i < ids.length; i++) {
      for (let j = i + 1; j < ids.length; j++) {
        const a = ids[i], c = ids[j];
        if (state[a].in === c || state[c].in === a) continue;
        if (overlap(box(a), box(c)) > EPS * EPS)
          flag(a, objs[a].name + " lies on " + objs[c].name + "; objects may not be on top of one another");
      }
    }
    return {bad: bad, msgs: msgs};
  }

  function check() {
    const p = problems();
    data.objects.forEach(function (o) { els[o.id].classList.toggle("bad", !!p.bad[o.id]); });
    const left = data.objects.filter(function (o) { return !state[o.id]; }).length;
    if (locked) {  // the page's own notice says so, once; the message stays empty
      submitBtn.disabled = true;
      show("", "info");
      return p;
    }
    // Save waits until every object is placed, none is held, and no rule is broken
    submitBtn.disabled = left > 0 || !!held || p.msgs.length > 0;
    if (p.msgs.length) {
      show((p.msgs.length === 1 ? "One rule is" : p.msgs.length + " rules are") +
           " broken; Save is enabled once they are fixed:", "warn", p.msgs);
    } else if (left) show(left + (left === 1 ? " object" : " objects") + " still to place.", "info");
    else show("All objects placed. Save this desk when you are happy with it.", "ok");
    return p;
  }

  // The message box: a line and, for broken rules, a list; however long, it scrolls inside its own box
  // (style.css caps its height), so it never pushes Save or the tray out of view or covers them.
  function show(text, kind, items) {
    msgEl.textContent = text;
    msgEl.className = "message " + kind;
    msgEl.hidden = !text;
    if (items && items.length) {
      const ul = document.createElement("ul");
      items.forEach(function (m) {
        const li = document.createElement("li");
        li.textContent = m;  // textContent: names are never parsed as HTML
        ul.appendChild(li);
      });
      msgEl.appendChild(ul);
    }
  }

  function saveDraft() {
    try { localStorage.setItem(draftKey, JSON.stringify(state)); } catch (e) { /* private mode: no drafts */ }
  }

  function toDesk(clientX, clientY) {
    const r = deskEl.getBoundingClientRect();
    const px = clientX - r.left - deskEl.clientLeft, py = clientY - r.top - deskEl.clientTop;
    return [px / scale - W / 2, D / 2 - py / scale];
  }

  function containerAt(x, y, self) {
    for (const id in state) {
      if (id === self || !objs[id].container || state[id].in) continue;
      const b = box(id);
      if (x >= b[0] && x <= b[2] && y >= b[1] && y <= b[3]) return id;
    }
    return null;
  }

  function slotIn(cid, self) {
    const c = objs[cid], cs = state[cid];
    const taken = Object.keys(state).filter(function (id) { return id !== self && state[id].in === cid; });
    const up = objs[self].upright;
    for (let k = 0; k < SLOTS.length; k++) {
      const x = cs.x + SLOTS[k][0] * (c.w - up[0]) / 2, y = cs.y + SLOTS[k][1] * (c.d - up[1]) / 2;
      const clash = taken.some(function (id) {
        return Math.abs(state[id].x - x) < (up[0] + dims(id)[0]) / 2 && Math.abs(state[id].y - y) < (up[1] + dims(id)[1]) / 2;
      });
      if (!clash) return [x, y];
    }
    return null;
  }

  let drag = null;
  let lastClick = null;

  function startDrag(ev) {
    if (ev.button !== 0) return;
    ev.preventDefault();
    const el = ev.currentTarget, r = el.getBoundingClientRect();
    if (held) drop(held.id, true);
    drag = {id: el.dataset.id, el: el, dx: ev.clientX - (r.left + r.width / 2), dy: ev.clientY - (r.top + r.height / 2),
            w: r.width, h: r.height, x0: ev.clientX, y0: ev.clientY};
    if (el.parentElement === trayEl) {  // keep its place in the tray, so nothing moves under the pointer
      placeholder.style.width = r.width + "px";
      placeholder.style.height = r.height + "px";
      trayEl.replaceChild(placeholder, el);
    }
    document.body.appendChild(el);
    el.classList.add("dragging");
    el.style.position = "fixed";
    follow(ev);
    window.addEventListener("pointermove", follow);
    window.addEventListener("pointerup", endDrag);
    window.addEventListener("pointercancel", endDrag);
  }

  function follow(ev) {
    if (!drag) return;
    drag.el.style.left = (ev.clientX - drag.dx - drag.w / 2) + "px";
    drag.el.style.top = (ev.clientY - drag.dy - drag.h / 2) + "px";
  }

  function endDrag(ev) {
    if (!drag) return;
    window.removeEventListener("pointermove", follow);
    window.removeEventListener("pointerup", endDrag);
    window.removeEventListener("pointercancel", endDrag);
    const id = drag.id, o = objs[id];
    drag.el.classList.remove("dragging");
    if (placeholder.parentElement) placeholder.remove();
    const c = toDesk(ev.clientX - drag.dx, ev.clientY - drag.dy);
    const old = state[id];
    const onDesk = Math.abs(c[0]) <= W / 2 && Math.abs(c[1]) <= D / 2;
    // A press without a move is a click; two clicks on the same object make a double-click, which turns it.
    // (Native dblclick does not survive the element being lifted out of the page during a press.)
    const still = Math.abs(ev.clientX - drag.x0) < 4 && Math.abs(ev.clientY - drag.y0) < 4;
    drag = null;
    if (still && old) {
      const now = Date.now();
      const twice = lastClick && lastClick.id === id && now - lastClick.t < 500;
      lastClick = twice ? null : {id: id, t: now};
      if (twice) turn(id); else drawAll();
      return;
    }
    if (!onDesk) {
      delete state[id];
      Object.keys(state).forEach(function (k) { if (state[k].in === id) delete state[k]; });
    } else {
      place(id, c[0], c[1], old);
    }
    finish();
  }

  // Put object id at desk point (x, y): into a container's free slot when a writing tool is dropped onto one,
  // else there (clamped onto the desk, keeping its turn); what stands in a moved container moves with it.
  function place(id, x, y, old, turned) {
    const o = objs[id];
    const cid = o.writing ? containerAt(x, y, id) : null;
    const slot = cid ? slotIn(cid, id) : null;
    if (cid && slot) {
      state[id] = {x: slot[0], y: slot[1], in: cid};
    } else {
      state[id] = {x: x, y: y, in: null};
      // moving keeps the turn (``turned``: the turn it has now, when it was turned while held)
      if (turned === undefined ? (old && old.rot === 90 && !old.in) : turned) state[id].rot = 90;
      const wd = dims(id);  // keep the whole footprint on the desk
      state[id].x = Math.max(-W / 2 + wd[0] / 2, Math.min(W / 2 - wd[0] / 2, state[id].x));
      state[id].y = Math.max(-D / 2 + wd[1] / 2, Math.min(D / 2 - wd[1] / 2, state[id].y));
    }
    if (old && o.container) {  // what stands in a container moves with it
      const mx = state[id].x - old.x, my = state[id].y - old.y;
      Object.keys(state).forEach(function (k) {
        if (state[k].in === id) { state[k].x += mx; state[k].y += my; }
      });
    }
  }

  function finish() {
    Object.keys(state).forEach(function (k) {
      state[k].x = Math.round(state[k].x * 10000) / 10000;
      state[k].y = Math.round(state[k].y * 10000) / 10000;
    });
    saveDraft();
    drawAll();
  }

  // --- the keyboard: pick up, move, turn, put down ----------------------------------------------
  let held = null;  // {id, before: the state before pick-up (null: from the tray), kids: contained tools' states}

  // The [width, depth] of an object's label in desk metres: [0, 0] without one or for an object standing
  // in a container (it shows no label).
  function labelSize(id) {
    const el = els[id], lab = el && el.querySelector(".label");
    if (!lab || (state[id] && state[id].in)) return [0, 0];
    return [lab.offsetWidth / scale, lab.offsetHeight / scale];
  }

  // The box an object takes on the desk with its label (centred under it), in desk metres, with a gap
  // around it; ``at`` = [x, y] or its state; ``lsize``: its labelSize, when the caller has read it already.
  function labelledBox(id, at, wd, lsize) {
    const ls = lsize || labelSize(id), lw = ls[0], lh = ls[1];
    const half = Math.max(wd[0], lw) / 2, g = 0.02;
    return [at[0] - half - g, at[1] - wd[1] / 2 - lh - g, at[0] + half + g, at[1] + wd[1] / 2 + g];
  }

  function freeSpot(id) {
    // A spot where the object and its label clear every other object and label: in the quadrant holding
    // the fewest objects (1, 2, 3, 4 on ties), the free spot nearest that quadrant's centre on a 1 cm grid,
    // so that objects placed one after another spread out instead of lining up along an edge.
    const o = objs[id], wd = [o.w, o.d], step = 0.01;
    const others = Object.keys(state).filter(function (k) { return k !== id; });
    const boxes = others.map(function (k) { return labelledBox(k, [state[k].x, state[k].y], dims(k)); });
    const quads = [[1, 1], [-1, 1], [-1, -1], [1, -1]];
    const count = quads.map(function (q) {
      return others.filter(function (k) { return state[k].x * q[0] > 0 && state[k].y * q[1] > 0; }).length;
    });
    const order = [0, 1, 2, 3].sort(function (a, b) { return count[a] - count[b] || a - b; });
    // the label's size, read once: nothing on the page changes while the grid is searched, so a lookup and
    // two layout reads at each of its thousands of points would give the same size each time
    const lsize = labelSize(id);
    let best = null;
    for (const qi of order) {
      const q = quads[qi], cx = q[0] * W / 4, cy = q[1] * D / 4;
      for (let x = q[0] * (wd[0] / 2 + 0.005); Math.abs(x) + wd[0] / 2 <= W / 2; x += q[0] * step) {
        for (let y = q[1] * (wd[1] / 2 + 0.005); Math.abs(y) + wd[1] / 2 <= D / 2; y += q[1] * step) {
          const b = labelledBox(id, [x, y], wd, lsize);
          if (b[0] < -W / 2 || b[2] > W / 2 || b[1] < -D / 2 || b[3] > D / 2) continue;  // label on the desk
          const clash = boxes.some(function (ob) { return overlap(b, ob) > 0; });
          if (clash) continue;
          const dist = (x - cx) * (x - cx) + (y - cy) * (y - cy);
          if (!best || dist < best[2]) best = [x, y, dist];
        }
      }
      if (best) return [best[0], best[1]];
    }
    return [W / 4, D / 4];  // the desk is full: the quadrant's centre, the rules then say what clashes
  }

  function pickUp(id) {
    const kids = {};
    Object.keys(state).forEach(function (k) { if (state[k].in === id) kids[k] = Object.assign({}, state[k]); });
    held = {id: id, before: state[id] ? Object.assign({}, state[id]) : null, kids: kids};
    if (!state[id]) {
      const p = freeSpot(id);
      state[id] = {x: p[0], y: p[1], in: null};
    } else if (state[id].in) {
      state[id] = {x: state[id].x, y: state[id].y, in: null};  // lifted out of its container
    }
    els[id].classList.add("held");
    els[id].setAttribute("aria-pressed", "true");
    drawAll();
    els[id].focus();
    show(objs[id].name + " picked up: arrow keys move it, R turns it, Enter puts it down, Escape cancels.", "info");
  }

  function drop(id, keep) {
    const h = held;
    held = null;
    els[id].classList.remove("held");
    els[id].setAttribute("aria-pressed", "false");
    if (!keep) {  // Escape: back to where it was
      if (h.before) state[id] = h.before; else delete state[id];
      Object.keys(h.kids).forEach(function (k) { state[k] = h.kids[k]; });
    } else {
      const s = state[id];
      const old = h.before && !h.before.in ? h.before : null;
      // the tools in a container stayed where they were while it was held: place() moves them with it
      Object.keys(h.kids).forEach(function (k) { state[k] = Object.assign({}, h.kids[k]); });
      place(id, s.x, s.y, old, s.rot === 90);
    }
    finish();
    els[id].focus();
  }

  function onKey(ev) {
    const id = ev.currentTarget.dataset.id;
    const k = ev.key;
    if (k === "Enter" || k === " ") {
      ev.preventDefault();
      if (held && held.id === id) drop(id, true);
      else { if (held) drop(held.id, true); pickUp(id); }
    } else if (k === "Escape" && held && held.id === id) {
      ev.preventDefault();
      drop(id, false);
    } else if (k === "r" || k === "R") {
      ev.preventDefault();
      turn(id);
    } else if (held && held.id === id && k.indexOf("Arrow") === 0) {
      ev.preventDefault();
      const step = ev.shiftKey ? 0.05 : 0.01, s = state[id], wd = dims(id);
      if (k === "ArrowLeft") s.x -= step;
      if (k === "ArrowRight") s.x += step;
      if (k === "ArrowUp") s.y += step;
      if (k === "ArrowDown") s.y -= step;
      s.x = Math.max(-W / 2 + wd[0] / 2, Math.min(W / 2 - wd[0] / 2, s.x));
      s.y = Math.max(-D / 2 + wd[1] / 2, Math.min(D / 2 - wd[1] / 2, s.y));
      const mx = Math.round(s.x * 100), my = Math.round(s.y * 100);
      drawAll();
      show(objs[id].name + " at " + mx + " cm across, " + my + " cm deep. Enter puts it down.", "info");
    }
  }

  // A quarter turn (double-click or the R key) of an object lying on the desk.
  function turn(id) {
    const s = state[id];
    if (!s || s.in) return;
    if (s.rot === 90) delete s.rot; else s.rot = 90;
    const wd = dims(id);
    s.x = Math.max(-W / 2 + wd[0] / 2, Math.min(W / 2 - wd[0] / 2, s.x));
    s.y = Math.max(-D / 2 + wd[1] / 2, Math.min(D / 2 - wd[1] / 2, s.y));
    saveDraft();
    drawAll();
  }

  function submit() {
    submitBtn.disabled = true;
    show("Saving...", "info");
    fetch(data.submit, {
      method: "POST", credentials: "same-origin",
      headers: {"Content-Type": "application/json", "X-CSRF-Token": csrf},
      body: JSON.stringify({positions: state}),
    }).then(function (r) {
      return r.json().catch(function () { return {error: "the server answered " + r.status}; })
        .then(function (body) { return {ok: r.ok, body: body}; });
    }).then(function (res) {
      if (res.ok) {
        try { localStorage.removeItem(draftKey); } catch (e) { /* ignore */ }
        show("Saved.", "ok");
        window.location.assign(res.body.next);
      } else {
        show(res.body.error || "The desk could not be saved.", "error");
        submitBtn.disabled = false;
      }
    }).catch(function () {
      show("The desk could not be saved: no connection to the server. Your work is kept; try again.", "error");
      submitBtn.disabled = false;
    });
  }

  function restore() {
    let saved = data.placement;
    if (!saved && !locked) {
      try { saved = JSON.parse(localStorage.getItem(draftKey) || "null"); } catch (e) { saved = null; }
    }
    if (!saved) return;
    Object.keys(saved).forEach(function (id) {
      const s = saved[id];
      if (objs[id] && s && typeof s.x === "number" && typeof s.y === "number") {
        state[id] = {x: s.x, y: s.y, in: objs[s.in] ? s.in : null};
        if (s.rot === 90) state[id].rot = 90;
      }
    });
  }

  const placeholder = document.createElement("div");
  placeholder.className = "placeholder";
  placeholder.setAttribute("aria-hidden", "true");
  layoutDesk();
  data.objects.forEach(function (o) { els[o.id] = makeEl(o); });
  restore();
  drawAll();
  if (!locked) submitBtn.addEventListener("click", submit);
  // Re-lay out whenever the space changes (a window resize, a scrollbar appearing).
  let lastSize = "";
  function relayout() {
    const size = areaEl.clientWidth + "x" + window.innerHeight;
    if (size === lastSize || drag) return;  // the tray emptying changes neither
    lastSize = size;
    layoutDesk();
    drawAll();
  }
  lastSize = areaEl.clientWidth + "x" + window.innerHeight;
  if (window.ResizeObserver) new ResizeObserver(relayout).observe(areaEl);
  window.addEventListener("resize", relayout);
})();
