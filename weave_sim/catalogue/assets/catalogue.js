// weave-sim curtain catalogue: sorting, filtering and hover animations on index.html.
// Everything it needs is in the cards' data-* attributes: no request leaves the page.
(function () {
  "use strict";
  const main = document.getElementById("cards");
  const cards = Array.from(main.querySelectorAll(".card"));
  const sort = document.getElementById("sort");
  const weave = document.getElementById("weave");
  const model = document.getElementById("model");
  const find = document.getElementById("find");
  const shown = document.getElementById("shown");
  const TEXT = new Set(["name", "weave"]);

  function value(card, key) {
    const raw = card.dataset[key] || "";
    if (TEXT.has(key)) return raw.toLowerCase();
    const x = parseFloat(raw);
    return Number.isNaN(x) ? null : x;  // failed or unknown: always last
  }

  function compare(a, b) {
    const descending = sort.value.startsWith("-");
    const key = sort.value.replace(/^-/, "");
    const x = value(a, key), y = value(b, key);
    if (x === null || y === null) {
      if (x !== y) return x === null ? 1 : -1;
    } else if (x !== y) {
      return (x < y ? -1 : 1) * (descending ? -1 : 1);
    }
    return value(a, "name").localeCompare(value(b, "name"));
  }

  function update() {
    const text = find.value.trim().toLowerCase();
    let visible = 0;
    cards.sort(compare);
    for (const card of cards) {
      main.appendChild(card);
      const show = (!weave.value || card.dataset.weave === weave.value)
        && (!model.value || card.dataset.model === model.value)
        && (!text || (card.dataset.name || "").toLowerCase().includes(text));
      card.hidden = !show;
      visible += show ? 1 : 0;
    }
    shown.textContent = visible + " of " + cards.length + " shown";
  }

  for (const control of [sort, weave, model]) control.addEventListener("change", update);
  find.addEventListener("input", update);
  for (const img of main.querySelectorAll("img[data-animation]")) {
    const still = img.getAttribute("src");
    img.addEventListener("mouseenter", () => { img.src = img.dataset.animation; });
    img.addEventListener("mouseleave", () => { img.src = still; });
  }
  update();
})();
