// The shop page: /dashboard drawn as the floor plan, refreshed with conditional polls (If-None-Match).
"use strict";

(() => {
  const POLL_MS = 1000 * Number(document.body.dataset.pollS || 5);
  let etag = null;
  let last = null;
  let lastOk = null;

  function cell(v) {
    const title = `${v.spindle} (position ${v.position}): ${Yarn.STATUS_TEXT[v.status]}` +
      (v.flags.length ? ` — flags: ${v.flags.join(", ")}` : "");
    return Yarn.el("a", {class: `cell status-${v.status}`, href: `/ui/spindles/${encodeURIComponent(v.spindle)}`,
                         "data-spindle": v.spindle, "data-status": v.status, title},
      Yarn.el("span", {class: "st"}, Yarn.STATUS_TEXT[v.status] + (v.flags.length ? " (flag)" : "")),
      Yarn.el("span", {class: "mm"}, v.margin_mm === null ? "– mm" : `${Yarn.mm(v.margin_mm)} mm`),
      Yarn.el("span", {class: "eta", title: "predicted run-out"}, "out " + (v.predicted_empty_at ? Yarn.until(v.predicted_empty_at, true) : "–")),
      Yarn.el("span", {class: "age", "data-measured": v.measured_at || ""}, v.measured_at ? Yarn.since(v.measured_at, true) + " ago" : "never read"));
  }

  function floor(machines) {
    const rows = new Map();
    for (const m of machines) {
      if (!rows.has(m.row)) rows.set(m.row, []);
      rows.get(m.row).push(m);
    }
    const out = [];
    for (const [row, looms] of [...rows.entries()].sort((a, b) => a[0] - b[0])) {
      looms.sort((a, b) => a.column - b.column);
      out.push(Yarn.el("div", {class: "aisle"}, Yarn.el("h3", {}, `Row ${row}`),
        Yarn.el("div", {class: "looms"}, ...looms.map((m) => Yarn.el("div", {class: "loom", "data-machine": m.id},
          Yarn.el("div", {class: "loom-id"}, m.id),
          ...[...m.spindles].sort((a, b) => a.position - b.position).map(cell))))));
    }
    return out;
  }

  function plan(visits) {
    if (!visits.length) return [Yarn.el("tr", {}, Yarn.el("td", {colspan: 4, class: "muted"}, "Nothing due in the next 4 h"))];
    return visits.map((v) => Yarn.el("tr", {},
      Yarn.el("td", {}, Yarn.clock(v.due_at) + " (" + Yarn.until(v.due_at) + ")"),
      Yarn.el("td", {}, v.machine), Yarn.el("td", {}, String(v.row)),
      Yarn.el("td", {}, v.jobs.map((j) => `${j.spindle} (${Yarn.until(j.predicted_empty_at)})`).join(", "))));
  }

  function workers(list) {
    if (!list.length) return [Yarn.el("tr", {}, Yarn.el("td", {colspan: 5, class: "muted"}, "No capture worker has reported"))];
    return list.map((w) => Yarn.el("tr", {},
      Yarn.el("td", {}, w.worker_id),
      Yarn.el("td", {class: `camera camera-${w.camera_state}`}, w.camera_state + (w.camera_problem ? ": " + w.camera_problem : "")),
      Yarn.el("td", {}, w.last_frame_at ? Yarn.since(w.last_frame_at) + " ago" : "none"),
      Yarn.el("td", {}, String(w.queue_length)), Yarn.el("td", {}, w.last_station || "–")));
  }

  function counts(c) {
    return Object.entries(Yarn.STATUS_TEXT).map(([status, text]) =>
      Yarn.el("span", {class: `count status-${status}`, "data-status": status}, `${text} ${c[status] ?? 0}`));
  }

  function render(d) {
    document.getElementById("counts").replaceChildren(...counts(d.counts));
    document.getElementById("floor").replaceChildren(...floor(d.machines));
    document.querySelector("#plan tbody").replaceChildren(...plan(d.plan));
    document.querySelector("#workers tbody").replaceChildren(...workers(d.workers));
    if (!document.documentElement.dataset.rendered) document.documentElement.dataset.rendered = String(performance.now());
    document.documentElement.dataset.renders = String(Number(document.documentElement.dataset.renders || 0) + 1);
  }

  function ages() {  // between changes only the clock moves: age the readings here
    for (const span of document.querySelectorAll(".age[data-measured]")) {
      if (span.dataset.measured) span.textContent = Yarn.since(span.dataset.measured, true) + " ago";
    }
    document.getElementById("updated").textContent = lastOk ? "updated " + Yarn.since(lastOk) + " ago" : "";
  }

  async function poll() {
    try {
      const res = await Yarn.api("/dashboard", {headers: etag ? {"If-None-Match": etag} : {}});
      if (res.status === 200) {
        etag = res.headers.get("ETag");
        last = await res.json();
        render(last);
      } else if (res.status !== 304) {
        const body = await res.json().catch(() => ({}));
        throw new Error(body.detail || `HTTP ${res.status} from /dashboard`);
      }
      lastOk = new Date().toISOString();
      Yarn.showError(null);
    } catch (err) {
      Yarn.showError("Cannot read the shop: " + err.message + (last ? " (showing the last good data)" : ""));
    }
    ages();
    window.setTimeout(poll, POLL_MS);
  }

  document.addEventListener("DOMContentLoaded", poll);
})();
