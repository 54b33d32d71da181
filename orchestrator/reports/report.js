// The script of an orchestrate report (orchestrator/reports/page.py): unpacks plotly.js
// and the data stored in the page, draws each figure as it nears the window, keeps the
// time axes of all figures zoomed alike, and makes the sweep table sortable and
// filterable (the filter also dims the filtered-out cases in the plots).
"use strict";
(async () => {
  const note = document.getElementById("report-status");
  const say = (text) => { if (note) note.textContent = text; };
  if (typeof DecompressionStream === "undefined") {
    say("This browser cannot unpack the report's plots (no DecompressionStream): " +
        "open the file in a current Chromium, Firefox or Safari.");
    return;
  }
  const packed = (id) => {
    const text = document.getElementById(id).textContent.trim();
    const raw = atob(text);
    const bytes = new Uint8Array(raw.length);
    for (let i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
    return bytes;
  };
  const gunzip = async (bytes) => {
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("gzip"));
    return new Uint8Array(await new Response(stream).arrayBuffer());
  };
  let meta, blob;
  try {
    const [library, metaBytes, blobBytes] = await Promise.all(
      ["report-plotly", "report-meta", "report-blob"].map((id) => gunzip(packed(id))));
    const script = document.createElement("script");
    script.textContent = new TextDecoder().decode(library);
    document.head.appendChild(script);
    meta = JSON.parse(new TextDecoder().decode(metaBytes));
    blob = blobBytes;
  } catch (error) {
    say("The plots could not be unpacked: " + error);
    return;
  }
  const buffer = blob.buffer.slice(blob.byteOffset, blob.byteOffset + blob.byteLength);
  const arrays = meta.arrays.map(([offset, length, kind]) => kind === "f8"
    ? new Float64Array(buffer, offset, length) : new Float32Array(buffer, offset, length));
  const resolve = (node) => {
    if (Array.isArray(node)) return node.map(resolve);
    if (node && typeof node === "object") {
      if (Object.prototype.hasOwnProperty.call(node, "$a")) return arrays[node.$a];
      const out = {};
      for (const [key, value] of Object.entries(node)) out[key] = resolve(value);
      return out;
    }
    return node;
  };

  // -- figures, drawn when near the window ---------------------------------------------
  const config = { responsive: true, displaylogo: false, scrollZoom: false };
  const timeFigures = [];
  const shared = { range: null, busy: false };
  const drawnDivs = new Map();  // element -> its figure spec
  const follow = (source, event) => {
    if (shared.busy) return;
    let range = null;
    let auto = false;
    for (const [key, value] of Object.entries(event)) {
      const match = /^xaxis\d*\.(range\[([01])\]|range|autorange)$/.exec(key);
      if (!match) continue;
      if (match[1] === "autorange") auto = Boolean(value);
      else if (match[1] === "range") range = Array.from(value);
      else { range = range || [null, null]; range[Number(match[2])] = value; }
    }
    if (!auto && (!range || range[0] === null || range[1] === null)) return;
    shared.range = auto ? null : range;
    const update = auto ? { "xaxis.autorange": true } : { "xaxis.range": range };
    shared.busy = true;
    Promise.all(timeFigures.filter((div) => div !== source)
      .map((div) => Plotly.relayout(div, update)))
      .finally(() => { shared.busy = false; });
  };
  let drawn = 0;
  const draw = async (spec) => {
    const div = document.getElementById(spec.id);
    if (!div || div.dataset.drawn) return;
    div.dataset.drawn = "yes";
    const layout = resolve(spec.layout);
    if (spec.time_axis && shared.range) {
      layout.xaxis = Object.assign(layout.xaxis || {}, { range: shared.range.slice(),
                                                          autorange: false });
    }
    await Plotly.newPlot(div, resolve(spec.data), layout, config);
    drawnDivs.set(div, spec);
    if (spec.time_axis) {
      timeFigures.push(div);
      div.on("plotly_relayout", (event) => follow(div, event));
    }
    if (spec.points && selection) dim(div, selection);
    drawn += 1;
    if (note && drawn === 1) note.remove();
  };
  const specs = new Map(meta.figures.map((spec) => [spec.id, spec]));
  if (!specs.size && note) note.remove();
  const observer = new IntersectionObserver((entries) => {
    for (const entry of entries) {
      if (!entry.isIntersecting) continue;
      observer.unobserve(entry.target);
      draw(specs.get(entry.target.id)).catch((error) => say("A plot failed: " + error));
    }
  }, { rootMargin: "600px 0px" });
  for (const spec of specs.values()) {
    const div = document.getElementById(spec.id);
    if (div) observer.observe(div);
  }
  window.addEventListener("beforeprint", () => {
    for (const spec of specs.values()) draw(spec);
  });

  // -- the sweep table: sort, filter, dim the filtered-out cases ------------------------
  let selection = null;  // Set of row indices that pass the filter, null for all
  const dim = (div, rows) => {
    const picked = div.data.map((trace) => {
      if (!rows || !trace.customdata) return null;
      const keep = [];
      for (let i = 0; i < trace.customdata.length; i++) {
        if (rows.has(trace.customdata[i])) keep.push(i);
      }
      return keep;
    });
    Plotly.restyle(div, { selectedpoints: picked });
  };
  const spec = meta.table;
  const holder = spec && document.getElementById(spec.id);
  if (!holder) return;
  const columns = spec.columns;
  const rows = spec.rows;
  const shown = spec.shown || 1000;
  const text = rows.map((row) => row.map((cell) => cell === null ? "" : String(cell)));
  const order = rows.map((_, i) => i);
  let sortBy = -1;
  let descending = false;
  const tableElement = document.createElement("table");
  tableElement.className = "cases";
  const head = tableElement.createTHead();
  const titles = head.insertRow();
  const filters = head.insertRow();
  const inputs = [];
  columns.forEach((column, k) => {
    const th = document.createElement("th");
    th.textContent = column.label;
    th.title = "sort by " + column.label + (column.unit ? " [" + column.unit + "]" : "");
    th.className = "sortable";
    th.addEventListener("click", () => {
      descending = sortBy === k ? !descending : false;
      sortBy = k;
      refresh();
    });
    titles.appendChild(th);
    const cell = document.createElement("th");
    const input = document.createElement("input");
    input.type = "search";
    input.placeholder = column.numeric ? "> 1, 0..2" : "contains";
    input.setAttribute("aria-label", "filter " + column.label);
    input.addEventListener("input", () => refresh());
    inputs.push(input);
    cell.appendChild(input);
    filters.appendChild(cell);
  });
  const body = tableElement.createTBody();
  const count = document.createElement("p");
  count.className = "note";
  const everywhere = document.createElement("input");
  everywhere.type = "search";
  everywhere.placeholder = "filter every column";
  everywhere.className = "filter-all";
  everywhere.addEventListener("input", () => refresh());
  holder.append(everywhere, count, tableElement);

  const test = (query, k) => {
    // A numeric column takes "> x", ">= x", "< x", "<= x", "= x", "a..b"; anything
    // else (and every text column) matches as a substring, "!" before it negates.
    query = query.trim();
    if (!query) return null;
    if (columns[k].numeric) {
      const between = /^(-?[\d.eE+-]+)\s*\.\.\s*(-?[\d.eE+-]+)$/.exec(query);
      if (between) {
        const [low, high] = [Number(between[1]), Number(between[2])];
        return (i) => rows[i][k] !== null && rows[i][k] >= low && rows[i][k] <= high;
      }
      const compare = /^(<=|>=|<|>|=)\s*(-?[\d.eE+-]+)$/.exec(query);
      if (compare) {
        const value = Number(compare[2]);
        const op = { "<": (a) => a < value, "<=": (a) => a <= value, ">": (a) => a > value,
                     ">=": (a) => a >= value, "=": (a) => a === value }[compare[1]];
        return (i) => rows[i][k] !== null && op(rows[i][k]);
      }
    }
    const negate = query.startsWith("!");
    const needle = (negate ? query.slice(1) : query).toLowerCase();
    return (i) => text[i][k].toLowerCase().includes(needle) !== negate;
  };
  const refresh = () => {
    const tests = inputs.map((input, k) => test(input.value, k)).filter(Boolean);
    const needle = everywhere.value.trim().toLowerCase();
    if (needle) tests.push((i) => text[i].some((cell) => cell.toLowerCase().includes(needle)));
    if (sortBy >= 0) {
      const k = sortBy;
      order.sort((a, b) => {
        const [x, y] = [rows[a][k], rows[b][k]];
        if (x === y) return a - b;
        if (x === null) return 1;  // empty cells last either way
        if (y === null) return -1;
        const less = columns[k].numeric ? x < y : String(x).localeCompare(String(y)) < 0;
        return (less ? -1 : 1) * (descending ? -1 : 1);
      });
    }
    Array.from(titles.cells).forEach((th, k) => {
      th.dataset.sort = k === sortBy ? (descending ? "desc" : "asc") : "";
    });
    const passing = order.filter((i) => tests.every((t) => t(i)));
    body.replaceChildren();
    for (const i of passing.slice(0, shown)) {
      const tr = body.insertRow();
      tr.className = "case-" + spec.classes[i];
      rows[i].forEach((cell, k) => {
        const td = tr.insertCell();
        td.textContent = cell === null ? "" : (columns[k].numeric && typeof cell === "number"
          ? Number(cell.toPrecision(6)).toString() : String(cell));
        if (columns[k].numeric) td.className = "number";
        else if (td.textContent.length > 30) td.title = td.textContent;  // cut to one line
      });
    }
    count.textContent = passing.length + " of " + rows.length + " cases" +
      (passing.length > shown ? "; the first " + shown + " shown (filter to see others)" : "");
    selection = tests.length ? new Set(passing) : null;
    for (const [div, figure] of drawnDivs) if (figure.points) dim(div, selection);
  };
  refresh();
})();
