// Shared by every page: the API key, reading the JSON API with it, errors, and formatting.
// Everything shown is set as text (textContent), never as markup: no reading can inject a script.
"use strict";

const Yarn = (() => {
  const KEY = "yarn-margin-api-key";
  const STATUS_TEXT = {ok: "OK", low: "LOW", critical: "CRITICAL", empty: "EMPTY", stale: "STALE", unknown: "NO DATA"};

  function key() { return window.localStorage.getItem(KEY); }

  function headers(extra) {
    const h = Object.assign({Accept: "application/json"}, extra || {});
    const k = key();
    if (k) h["X-API-Key"] = k;
    return h;
  }

  // fetch with the key; a 401 or 403 opens the key form and throws. Returns the Response (304 included).
  async function api(path, options) {
    const opts = Object.assign({cache: "no-store"}, options || {});
    opts.headers = headers(opts.headers);
    const res = await fetch(path, opts);
    if (res.status === 401 || res.status === 403) {
      const problem = await res.json().catch(() => ({}));
      askKey(problem.detail || res.statusText);
      throw new Error(problem.detail || ("HTTP " + res.status));
    }
    return res;
  }

  async function json(path, options) {
    const res = await api(path, options);
    const body = await res.json().catch(() => null);
    if (!res.ok) throw new Error((body && body.detail) || ("HTTP " + res.status + " from " + path));
    return body;
  }

  function askKey(why) {
    const form = document.getElementById("key-form");
    if (why) document.getElementById("key-why").textContent = why + ". A reader key shows the shop; measuring " +
      "needs a writer key. The key is kept in this browser only.";
    form.hidden = false;
    document.getElementById("key-input").focus();
  }

  function showError(message) {
    const el = document.getElementById("error");
    el.textContent = message || "";
    el.hidden = !message;
  }

  function el(tag, attrs, ...children) {
    const node = document.createElement(tag);
    for (const [name, value] of Object.entries(attrs || {})) {
      if (value === null || value === undefined || value === false) continue;
      if (name === "class") node.className = value; else node.setAttribute(name, value);
    }
    for (const child of children) {
      if (child === null || child === undefined) continue;
      node.append(child instanceof Node ? child : String(child));
    }
    return node;
  }

  function duration(seconds, short) {
    const s = Math.abs(seconds);
    if (short) {  // for a 100-pixel cell: 45s, 12m, 3h10, 2.1d
      if (s < 90) return Math.round(s) + "s";
      const minutes = Math.round(s / 60);
      if (minutes < 90) return minutes + "m";
      if (s < 172800) return Math.floor(minutes / 60) + "h" + String(minutes % 60).padStart(2, "0");
      return (s / 86400).toFixed(1) + "d";
    }
    if (s < 90) return Math.round(s) + " s";
    const minutes = Math.round(s / 60);
    if (minutes < 90) return minutes + " min";
    if (s < 172800) return Math.floor(minutes / 60) + " h " + (minutes % 60) + " min";
    return (s / 86400).toFixed(1) + " d";
  }

  function since(iso, short) { return iso ? duration((Date.now() - Date.parse(iso)) / 1000, short) : "–"; }
  function until(iso, short) {
    if (!iso) return "–";
    const s = (Date.parse(iso) - Date.now()) / 1000;
    return s <= 0 ? "now" : "in " + duration(s, short);
  }
  function clock(iso) {
    if (!iso) return "–";
    const d = new Date(iso);
    return d.toLocaleString(undefined, {month: "short", day: "numeric", hour: "2-digit", minute: "2-digit"});
  }
  function mm(v, digits) { return v === null || v === undefined ? "–" : Number(v).toFixed(digits ?? 1); }

  function initKeyForm() {
    const form = document.getElementById("key-form");
    document.getElementById("key-button").addEventListener("click", () => { form.hidden = !form.hidden; });
    document.getElementById("key-forget").addEventListener("click", () => {
      window.localStorage.removeItem(KEY);
      window.location.reload();
    });
    form.addEventListener("submit", (event) => {
      event.preventDefault();
      window.localStorage.setItem(KEY, document.getElementById("key-input").value.trim());
      window.location.reload();
    });
  }

  document.addEventListener("DOMContentLoaded", initKeyForm);
  return {api, json, showError, el, since, until, clock, duration, mm, STATUS_TEXT, key};
})();
