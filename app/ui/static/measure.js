// The ad-hoc measurement form: POST /measure with overlay=true, then the reading and its picture.
"use strict";

(() => {
  function summary(result) {
    const rows = result.bobbins.map((b, i) => Yarn.el("tr", {},
      Yarn.el("td", {}, String(i + 1)), Yarn.el("td", {}, `${Yarn.mm(b.radius_mm, 2)} ± ${Yarn.mm(b.uncertainty_mm, 2)}`),
      Yarn.el("td", {}, Yarn.mm(b.core_radius_mm, 2) + (b.core_source ? ` (${b.core_source})` : "")),
      Yarn.el("td", {}, Yarn.mm(b.margin_mm, 2)), Yarn.el("td", {}, Yarn.mm(b.distance_mm, 0)),
      Yarn.el("td", {}, b.shape || "–"), Yarn.el("td", {}, b.flags.join(", ") || "none")));
    const table = Yarn.el("table", {class: "result"},
      Yarn.el("thead", {}, Yarn.el("tr", {}, ...["bobbin", "radius mm", "core mm", "margin mm", "distance mm", "shape", "flags"].map((t) => Yarn.el("th", {}, t)))),
      Yarn.el("tbody", {}, ...rows));
    const stored = result.stored_ids.length ? Yarn.el("p", {}, `Stored as reading ${result.stored_ids.join(", ")}.`) : null;
    return [Yarn.el("p", {class: "ok"}, `Measured in ${Math.round(result.elapsed_ms)} ms with ${result.method}.`), table, stored]
      .filter((node) => node !== null);
  }

  function picture(p) {
    const img = document.getElementById("measure-picture");
    img.hidden = !p;
    if (p) { img.src = `data:${p.media_type};base64,${p.data_base64}`; img.width = p.width; img.height = p.height; }
  }

  async function submit(event) {
    event.preventDefault();
    const form = event.target;
    const data = new FormData();
    for (const name of ["frame", "left", "right"]) {
      const file = form.elements[name].files[0];
      if (file) data.append(name, file);
    }
    for (const name of ["roi", "spindle_id"]) {
      const value = form.elements[name].value.trim();
      if (value) data.append(name, value);
    }
    data.append("overlay", "true");
    const status = document.getElementById("measure-status");
    status.textContent = "Measuring…";
    document.getElementById("measure-submit").disabled = true;
    const t0 = performance.now();
    try {
      const res = await Yarn.api("/measure", {method: "POST", body: data});
      const body = await res.json().catch(() => ({detail: `HTTP ${res.status}`}));
      const box = document.getElementById("measure-result");
      box.hidden = false;
      box.dataset.outcome = res.ok ? "measured" : "failed";
      if (res.ok) {
        document.getElementById("measure-summary").replaceChildren(...summary(body));
      } else {
        document.getElementById("measure-summary").replaceChildren(
          Yarn.el("p", {class: "error"}, `${body.title || "Failed"}: ${body.detail}` + (body.field ? ` (field ${body.field})` : "")));
      }
      picture(body.picture);
      status.textContent = `Answer in ${Math.round(performance.now() - t0)} ms`;
      Yarn.showError(null);
    } catch (err) {
      status.textContent = "";
      Yarn.showError("Cannot measure: " + err.message);
    } finally {
      document.getElementById("measure-submit").disabled = false;
    }
  }

  async function spindles() {
    try {
      const page = await Yarn.json("/spindles?limit=1000");
      document.getElementById("spindle-ids").replaceChildren(...page.items.map((s) => Yarn.el("option", {value: s.spindle})));
    } catch (err) { /* the list is a convenience; the form works without it */ }
  }

  document.addEventListener("DOMContentLoaded", () => {
    document.getElementById("measure-form").addEventListener("submit", submit);
    spindles();
  });
})();
