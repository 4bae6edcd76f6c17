// Progressive enhancement: a "copy" button for each element marked with data-copy-target.
// Without JavaScript (or without the clipboard API) the text stays selectable in its <pre>.
"use strict";
document.addEventListener("DOMContentLoaded", function () {
  if (!navigator.clipboard) { return; }
  document.querySelectorAll("[data-copy-target]").forEach(function (slot) {
    var source = document.getElementById(slot.getAttribute("data-copy-target"));
    if (!source) { return; }
    var button = document.createElement("button");
    button.type = "button";
    button.className = "copy";
    button.textContent = slot.getAttribute("data-copy-label") || "Copy";
    var status = document.createElement("span");
    status.className = "copy-status";
    status.setAttribute("role", "status");
    button.addEventListener("click", function () {
      navigator.clipboard.writeText(source.textContent).then(function () {
        status.textContent = "Copied.";
      }, function () {
        status.textContent = "Could not copy: select the text and copy it by hand.";
      });
    });
    slot.appendChild(button);
    slot.appendChild(status);
  });
});
