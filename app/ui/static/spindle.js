// A spindle's page: its margin and forecast, the server-drawn chart (SVG), readings, changes, pictures.
"use strict";

(() => {
  const id = document.body.dataset.spindle;
  const base = `/spindles/${encodeURIComponent(id)}`;
  const POLL_MS = 1000 * Math.max(6 * Number(document.body.dataset.pollS || 5), 30);  // a chart changes slowly

  function fact(label, value) { return Yarn.el("div", {class: "fact"}, Yarn.el("span", {class: "label"}, label), Yarn.el("span", {class: "value"}, value)); }

  function margin(m, p) {
    return [
      Yarn.el("div", {class: `fact status status-${m.status}`, "data-status": m.status}, Yarn.STATUS_TEXT[m.status]),
      fact("margin", `${Yarn.mm(m.margin_mm)} mm` + (m.margin_pct === null ? "" : ` (${Yarn.mm(m.margin_pct, 0)} %)`)),
      fact("package radius", m.radius_mm === null ? "–" : `${Yarn.mm(m.radius_mm, 2)} ± ${Yarn.mm(m.uncertainty_mm, 2)} mm`),
      fact("yarn left", m.remaining_length_m === null ? "–" : `${Math.round(m.remaining_length_m)} m, ${Yarn.mm(m.remaining_mass_g, 0)} g`),
      fact("read", m.measured_at ? `${Yarn.clock(m.measured_at)} (${Yarn.since(m.measured_at)} ago)` : "never"),
      fact("run-out", p.predicted_empty_at ? `${Yarn.clock(p.predicted_empty_at)} (${Yarn.until(p.predicted_empty_at)})` : "–"),
      fact("95 % interval", p.predicted_empty_interval ? p.predicted_empty_interval.map(Yarn.clock).join(" – ") : "–"),
      fact("forecast", p.state.replace("_", " ") + (p.rate_m_per_min ? `, ${Yarn.mm(p.rate_m_per_min, 1)} m/min` : "")),
      fact("machine", `${m.machine}, position ${m.position}`),
    ];
  }

  async function showPicture(url) {
    const res = await Yarn.api(url);
    if (!res.ok) { Yarn.showError(`No picture: HTTP ${res.status}`); return; }
    const img = document.getElementById("picture");
    img.src = URL.createObjectURL(await res.blob());
    document.getElementById("picture-box").hidden = false;
    img.scrollIntoView({behavior: "smooth"});
  }

  function readings(items) {
    return items.map((r) => Yarn.el("tr", {class: r.flags.length ? "flagged" : null},
      Yarn.el("td", {}, Yarn.clock(r.measured_at)), Yarn.el("td", {}, Yarn.mm(r.radius_mm, 2)),
      Yarn.el("td", {}, Yarn.mm(r.uncertainty_mm, 2)), Yarn.el("td", {}, Yarn.mm(r.margin_mm, 2)),
      Yarn.el("td", {}, r.source), Yarn.el("td", {}, r.flags.join(", ")),
      Yarn.el("td", {}, r.picture_url ? Yarn.el("a", {href: r.picture_url, class: "picture-link"}, "picture") : "")));
  }

  function changes(items) {
    if (!items.length) return [Yarn.el("tr", {}, Yarn.el("td", {colspan: 3, class: "muted"}, "none recorded"))];
    return items.map((c) => Yarn.el("tr", {}, Yarn.el("td", {}, Yarn.clock(c.changed_at)),
      Yarn.el("td", {}, c.source === "operator" ? `operator ${c.operator || ""}` : "detected in the readings"),
      Yarn.el("td", {}, c.evidence ? Object.entries(c.evidence).map(([k, v]) => `${k} ${typeof v === "number" ? v.toFixed(2) : v}`).join(", ") : (c.note || ""))));
  }

  async function load() {
    try {
      const hours = document.getElementById("hours").value;
      const [m, p, h, c, svg] = await Promise.all([
        Yarn.json(`${base}/margin`), Yarn.json(`${base}/prediction`), Yarn.json(`${base}/measurements?limit=20`),
        Yarn.json(`${base}/changes?limit=20`),
        Yarn.api(`${base}/chart.svg?hours=${hours}`).then((r) => r.ok ? r.text() : Promise.reject(new Error(`chart: HTTP ${r.status}`)))]);
      document.getElementById("margin").replaceChildren(...margin(m, p));
      const doc = new DOMParser().parseFromString(svg, "image/svg+xml");  // markup drawn and escaped by the server
      document.getElementById("chart").replaceChildren(document.importNode(doc.documentElement, true));
      document.querySelector("#readings tbody").replaceChildren(...readings(h.items));
      document.querySelector("#changes tbody").replaceChildren(...changes(c));
      document.getElementById("updated").textContent = "updated " + new Date().toLocaleTimeString();
      document.documentElement.dataset.rendered = String(performance.now());
      Yarn.showError(null);
    } catch (err) {
      Yarn.showError(`Cannot read spindle ${id}: ${err.message}`);
    }
  }

  document.addEventListener("DOMContentLoaded", () => {
    document.getElementById("hours").addEventListener("change", load);
    document.addEventListener("click", (event) => {  // pictures need the key: fetch them, do not navigate
      const link = event.target.closest("a.picture-link, #chart a");
      if (!link) return;
      event.preventDefault();
      showPicture(link.getAttribute("href"));
    });
    load();
    window.setInterval(load, POLL_MS);
  });
})();
