// The desk page: drag the scene's objects from the tray onto a top-down desk.
// Positions are in the desk frame (metres, origin at the desk centre, x east, y away from the participant);
// the rules below mirror deskorg/web/rules.py, which the server applies again on submit.
"use strict";

(function () {
  const data = JSON.parse(document.getElementById("scene-data").textContent);
  const csrf = document.getElementById("csrf").value;
  const deskEl = document.getElementById("desk");
  const trayEl = document.getElementById("tray");
  const msgEl = document.getElementById("message");
  const submitBtn = document.getElementById("submit-scene");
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

  function layoutDesk() {
    const avail = Math.min(deskEl.parentElement.clientWidth - 8, 960);
    scale = Math.round(avail) / W;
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
    el.addEventListener("pointerdown", startDrag);
    el.tabIndex = 0;
    el.addEventListener("keydown", function (ev) { if (ev.key === "r" || ev.key === "R") turn(o.id); });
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
    submitBtn.disabled = left > 0;
    if (p.msgs.length) show(p.msgs.join(". ") + ".", "warn");
    else if (left) show(left + (left === 1 ? " object" : " objects") + " still to place.", "info");
    else show("All objects placed. Save this desk when you are happy with it.", "ok");
    return p;
  }

  function show(text, kind) {
    msgEl.textContent = text;
    msgEl.className = "message " + kind;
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
    drag = {id: el.dataset.id, el: el, dx: ev.clientX - (r.left + r.width / 2), dy: ev.clientY - (r.top + r.height / 2),
            w: r.width, h: r.height, x0: ev.clientX, y0: ev.clientY};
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
      const cid = o.writing ? containerAt(c[0], c[1], id) : null;
      const slot = cid ? slotIn(cid, id) : null;
      if (cid && slot) {
        state[id] = {x: slot[0], y: slot[1], in: cid};
      } else {
        state[id] = {x: c[0], y: c[1], in: null};
        if (old && old.rot === 90 && !old.in) state[id].rot = 90;  // moving keeps the turn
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
    Object.keys(state).forEach(function (k) {
      state[k].x = Math.round(state[k].x * 10000) / 10000;
      state[k].y = Math.round(state[k].y * 10000) / 10000;
    });
    saveDraft();
    drawAll();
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
    if (!saved) {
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

  layoutDesk();
  data.objects.forEach(function (o) { els[o.id] = makeEl(o); });
  restore();
  drawAll();
  submitBtn.addEventListener("click", submit);
  // Re-lay out whenever the space changes (a window resize, a scrollbar appearing).
  let lastWidth = deskEl.parentElement.clientWidth;
  function relayout() {
    const w = deskEl.parentElement.clientWidth;
    if (w === lastWidth) return;  // height changes (the tray emptying) need nothing
    lastWidth = w;
    layoutDesk();
    drawAll();
  }
  if (window.ResizeObserver) new ResizeObserver(relayout).observe(deskEl.parentElement);
  else window.addEventListener("resize", relayout);
})();
