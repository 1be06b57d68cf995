/* uwlpd dataset browser: table sorting and filters, the frame player, the plots. No libraries,
   no network: every page carries its data in <script type="application/json" id="site-data">. */
(function () {
  "use strict";
  var SVG = "http://www.w3.org/2000/svg";
  var dataNode = document.getElementById("site-data");
  var data = dataNode ? JSON.parse(dataNode.textContent) : {};

  /* Pictures that fail to load are listed in a banner and in body[data-broken-assets]. */
  var broken = [];
  function markBroken(img) {
    if (broken.indexOf(img.getAttribute("src")) >= 0) return;
    broken.push(img.getAttribute("src"));
    document.body.setAttribute("data-broken-assets", String(broken.length));
    var banner = document.getElementById("broken-banner");
    if (!banner) {
      banner = document.createElement("div");
      banner.id = "broken-banner";
      banner.style.cssText = "background:#fde2e4;color:#8a1c2b;padding:8px 24px;font-size:13px";
      document.body.insertBefore(banner, document.body.firstChild);
    }
    banner.textContent = broken.length + " picture(s) of this page failed to load: " + broken.join(", ");
  }
  document.addEventListener("error", function (e) {
    if (e.target && e.target.tagName === "IMG") markBroken(e.target);
  }, true);
  window.addEventListener("load", function () {
    Array.prototype.forEach.call(document.images, function (img) {
      if (img.complete && img.naturalWidth === 0) markBroken(img);
    });
  });

  function el(name, attrs, parent) {
    var node = document.createElementNS(SVG, name);
    Object.keys(attrs).forEach(function (k) { node.setAttribute(k, attrs[k]); });
    if (parent) parent.appendChild(node);
    return node;
  }

  /* ---------- index: sort, filter, counts ---------- */
  function setupIndex() {
    var table = document.getElementById("trials");
    if (!table) return;
    var tbody = table.tBodies[0];
    var rows = Array.prototype.slice.call(tbody.rows);
    var selects = Array.prototype.slice.call(document.querySelectorAll(".filters select[data-var]"));
    var text = document.getElementById("filter-text");
    var bars = Array.prototype.slice.call(document.querySelectorAll(".bar[data-var]"));

    function apply() {
      var needle = text.value.trim().toLowerCase();
      var shown = 0, counts = {};
      rows.forEach(function (row) {
        var ok = !needle || row.getAttribute("data-trial-id").toLowerCase().indexOf(needle) >= 0;
        selects.forEach(function (s) {
          if (s.value && row.getAttribute("data-" + s.dataset.var) !== s.value) ok = false;
        });
        row.hidden = !ok;
        if (ok) {
          shown += 1;
          (data.variables || []).forEach(function (v) {
            var key = v + "=" + row.getAttribute("data-" + v);
            counts[key] = (counts[key] || 0) + 1;
          });
        }
      });
      bars.forEach(function (bar) {
        var total = Number(bar.dataset.total), n = counts[bar.dataset.var + "=" + bar.dataset.value] || 0;
        var all = bar.querySelector(".fill.all"), fill = bar.querySelector(".fill.shown");
        fill.style.width = (parseFloat(all.style.width) * n / total) + "%";
        bar.querySelector(".n").textContent = n === total ? String(total) : n + "/" + total;
        var sel = document.querySelector(".filters select[data-var='" + bar.dataset.var + "']");
        bar.classList.toggle("active", !!sel && sel.value === bar.dataset.value);
      });
      var label = document.getElementById("shown-count");
      label.textContent = shown + " of " + rows.length + " trials";
      table.setAttribute("data-shown", String(shown));
    }
    selects.forEach(function (s) { s.addEventListener("change", apply); });
    text.addEventListener("input", apply);
    document.getElementById("filter-reset").addEventListener("click", function () {
      selects.forEach(function (s) { s.value = ""; });
      text.value = "";
      apply();
    });
    bars.forEach(function (bar) {
      bar.addEventListener("click", function () {
        var sel = document.querySelector(".filters select[data-var='" + bar.dataset.var + "']");
        sel.value = sel.value === bar.dataset.value ? "" : bar.dataset.value;
        apply();
      });
    });

    var heads = Array.prototype.slice.call(table.tHead.rows[0].cells);
    heads.forEach(function (th, col) {
      var kind = th.getAttribute("data-sort");
      if (!kind) return;
      th.querySelector("button").addEventListener("click", function () {
        var up = th.getAttribute("aria-sort") !== "ascending";
        heads.forEach(function (h) { h.removeAttribute("aria-sort"); });
        th.setAttribute("aria-sort", up ? "ascending" : "descending");
        var keyed = rows.map(function (row, i) {
          var cell = row.cells[col];
          var raw = cell.getAttribute("data-value") || cell.textContent.trim();
          return { row: row, i: i, key: kind === "num" ? parseFloat(raw) : raw.toLowerCase() };
        });
        keyed.sort(function (a, b) {
          var ka = a.key, kb = b.key;
          if (kind === "num") { ka = isNaN(ka) ? -Infinity : ka; kb = isNaN(kb) ? -Infinity : kb; }
          var c = ka < kb ? -1 : ka > kb ? 1 : a.i - b.i;
          return up ? c : -c;
        });
        keyed.forEach(function (k) { tbody.appendChild(k.row); });
      });
    });
    apply();
  }

  /* ---------- plots ---------- */
  function plot(svg, values, opts) {
    var box = svg.getBoundingClientRect();
    var W = Math.max(box.width, 200), H = Math.max(box.height, 100);
    var left = 46, right = 8, top = 10, bottom = 22;
    svg.setAttribute("viewBox", "0 0 " + W + " " + H);
    while (svg.firstChild) svg.removeChild(svg.firstChild);
    var n = values.length, hi = Math.max.apply(null, values.concat([opts.floor || 1]));
    var lo = opts.lo !== undefined ? opts.lo : 0;
    function x(i) { return left + (n > 1 ? i / (n - 1) : 0.5) * (W - left - right); }
    function y(v) { return top + (1 - (v - lo) / (hi - lo || 1)) * (H - top - bottom); }
    [0, 0.5, 1].forEach(function (f) {
      var v = lo + f * (hi - lo);
      el("line", { x1: left, x2: W - right, y1: y(v), y2: y(v), "class": "grid" }, svg);
      el("text", { x: left - 4, y: y(v) + 3, "text-anchor": "end" }, svg).textContent = opts.fmt(v);
    });
    el("line", { x1: left, x2: left, y1: top, y2: H - bottom, "class": "axis" }, svg);
    el("line", { x1: left, x2: W - right, y1: H - bottom, y2: H - bottom, "class": "axis" }, svg);
    var ticks = 5;
    for (var t = 0; t <= ticks; t++) {
      var fi = Math.round(t * (n - 1) / ticks);
      el("text", { x: x(fi), y: H - 6, "text-anchor": "middle" }, svg).textContent = String(fi);
    }
    var pts = values.map(function (v, i) { return x(i).toFixed(1) + "," + y(v).toFixed(1); });
    if (opts.fillArea && n) {
      el("polygon", { points: x(0) + "," + y(lo) + " " + pts.join(" ") + " " + x(n - 1) + "," + y(lo),
                      "class": "area" }, svg);
    }
    var line = el("polyline", { points: pts.join(" "), "class": "series" }, svg);
    line.setAttribute("data-points", String(n));
    (opts.marks || []).forEach(function (i) {
      el("circle", { cx: x(i), cy: y(values[i]), r: 2.5, "class": "dropped" }, svg);
    });
    if (opts.nominal !== undefined) {
      el("line", { x1: left, x2: W - right, y1: y(opts.nominal), y2: y(opts.nominal), "class": "nominal" }, svg);
    }
    if (opts.onset !== null && opts.onset !== undefined) {
      el("line", { x1: x(opts.onset), x2: x(opts.onset), y1: top, y2: H - bottom, "class": "onset" }, svg);
      el("text", { x: x(opts.onset) + 4, y: top + 9, "class": "onset-label" }, svg).textContent =
        "onset " + opts.onset;
    }
    var cursor = el("line", { x1: x(0), x2: x(0), y1: top, y2: H - bottom, "class": "cursor" }, svg);
    svg.setAttribute("data-values", values.join(","));
    return {
      move: function (i) { cursor.setAttribute("x1", x(i)); cursor.setAttribute("x2", x(i)); },
      frameAt: function (clientX) {
        var b = svg.getBoundingClientRect(), px = (clientX - b.left) * W / b.width;
        return Math.max(0, Math.min(n - 1, Math.round((px - left) / (W - left - right) * (n - 1))));
      }
    };
  }

  function median(xs) {
    if (!xs.length) return 0;
    var s = xs.slice().sort(function (a, b) { return a - b; });
    return s[Math.floor(s.length / 2)];
  }

  /* ---------- trial page: the player ---------- */
  function setupTrial() {
    var player = document.getElementById("player");
    if (!player) return;
    var strips = Array.prototype.slice.call(player.querySelectorAll("img.strip"));
    var scrub = document.getElementById("scrub"), label = document.getElementById("frame-label");
    var h = data.tile[1], per = data.frames_per_strip, last = data.frames - 1;
    var times = data.time_s, area = data.area_px;
    var dt = [];
    for (var i = 1; i < times.length; i++) dt.push((times[i] - times[i - 1]) * 1000);
    var period = data.median_interval_ms || median(dt) || 33.3;
    var plots = [];
    var frame = 0, timer = null;

    var zoom = 1, viewport = document.getElementById("viewport"), rowWidth = data.tile[0] * data.views.length;
    var captions = Array.prototype.slice.call(player.querySelectorAll(".caption"));
    function setZoom(z) {
      zoom = z;
      viewport.style.width = (rowWidth * z) + "px";
      viewport.style.height = (h * z) + "px";
      strips.forEach(function (img) { img.style.width = (rowWidth * z) + "px"; img.style.height = "auto"; });
      captions.forEach(function (c) { c.style.width = (data.tile[0] * z) + "px"; });
      player.setAttribute("data-zoom", String(z));
      setFrame(frame);
    }
    function setFrame(k) {
      k = Math.max(0, Math.min(last, k | 0));
      frame = k;
      var s = Math.floor(k / per), row = k % per;
      strips.forEach(function (img, j) {
        img.classList.toggle("current", j === s);
        if (j === s) img.style.top = (-row * h * zoom) + "px";
      });
      player.setAttribute("data-frame", String(k));
      player.setAttribute("data-strip", strips[s].getAttribute("src"));
      player.setAttribute("data-row", String(row));
      scrub.value = String(k);
      label.textContent = "frame " + k + " / " + last + " · " + (times[k] || 0).toFixed(2) + " s · liquid " +
        area[k] + " px";
      plots.forEach(function (p) { p.move(k); });
      if (history.replaceState) history.replaceState(null, "", "#frame=" + k);
    }
    function stop() {
      if (timer !== null) { clearInterval(timer); timer = null; }
      document.getElementById("play").textContent = "▶";
    }
    function play() {
      var speed = parseFloat(document.getElementById("speed").value) || 1;
      stop();
      document.getElementById("play").textContent = "❚❚";
      timer = setInterval(function () { setFrame(frame >= last ? 0 : frame + 1); }, period / speed);
    }
    scrub.addEventListener("input", function () { stop(); setFrame(Number(scrub.value)); });
    document.getElementById("play").addEventListener("click", function () { timer === null ? play() : stop(); });
    function fitZoom() {
      var room = player.clientWidth - 32;
      return Math.max(1, Math.min(2, Math.floor(room / rowWidth * 4) / 4));
    }
    var zoomSelect = document.getElementById("zoom");
    zoomSelect.addEventListener("change", function () {
      setZoom(zoomSelect.value === "fit" ? fitZoom() : (parseFloat(zoomSelect.value) || 1));
    });
    document.getElementById("speed").addEventListener("change", function () { if (timer !== null) play(); });
    document.getElementById("step-back").addEventListener("click", function () { stop(); setFrame(frame - 1); });
    document.getElementById("step-next").addEventListener("click", function () { stop(); setFrame(frame + 1); });
    document.addEventListener("keydown", function (e) {
      if (e.target && (e.target.tagName === "INPUT" || e.target.tagName === "SELECT")) return;
      if (e.key === "ArrowLeft") { stop(); setFrame(frame - 1); e.preventDefault(); }
      if (e.key === "ArrowRight") { stop(); setFrame(frame + 1); e.preventDefault(); }
      if (e.key === " ") { timer === null ? play() : stop(); e.preventDefault(); }
    });

    var pixels = data.size[0] * data.size[1];
    var areaSvg = document.getElementById("area-plot");
    plots.push(plot(areaSvg, area, {
      onset: data.onset_frame, fillArea: true, floor: 1,
      fmt: function (v) { return (100 * v / pixels).toFixed(v && v / pixels < 0.01 ? 2 : 1) + "%"; }
    }));
    var syncSvg = document.getElementById("sync-plot");
    if (dt.length) {
      var drops = (data.gap_frames || []).map(function (f) { return f - 1; });
      var sync = plot(syncSvg, dt, { nominal: period, marks: drops, floor: period * 2, lo: 0,
                                     fmt: function (v) { return v.toFixed(0) + " ms"; } });
      syncSvg.setAttribute("data-dropped", String(drops.length));
      plots.push({ move: function (k) { sync.move(Math.max(0, k - 1)); }, frameAt: function (cx) {
        return sync.frameAt(cx) + 1; } });
      syncSvg.addEventListener("click", function (e) { stop(); setFrame(plots[1].frameAt(e.clientX)); });
    }
    areaSvg.addEventListener("click", function (e) { stop(); setFrame(plots[0].frameAt(e.clientX)); });

    var m = /frame=(\d+)/.exec(location.hash);
    frame = m ? Number(m[1]) : 0;
    setZoom(zoomSelect.value === "fit" ? fitZoom() : 1);
    document.body.setAttribute("data-ready", "1");
  }

  if (document.body.getAttribute("data-page") === "index") setupIndex();
  if (document.body.getAttribute("data-page") === "trial") setupTrial();
  if (!document.body.hasAttribute("data-ready")) document.body.setAttribute("data-ready", "1");
})();
