/* Error pages: "Go back" returns to the previous page (a script file, as the CSP forbids
 * javascript: links); without history or JavaScript the link's href applies. */
(function () {
  "use strict";
  document.addEventListener("click", (event) => {
    const link = event.target.closest ? event.target.closest("a[data-back]") : null;
    if (link && window.history.length > 1) {
      event.preventDefault();
      window.history.back();
    }
  });
})();
