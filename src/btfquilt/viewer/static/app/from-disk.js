// A page of `btfquilt export --html` opened from disk (file://): the browser lets it load
// neither its modules nor its files, so say so on the page, with the commands that help. A
// classic script: it runs where modules do not.
(function () {
  if (location.protocol !== "file:") return;
  fetch("package/material.json").then(
    () => {}, // this browser reads files from disk: the modules may run as well
    () => {
      let folder = decodeURIComponent(location.pathname.replace(/\/[^/]*$/, "")) || "/";
      if (/^\/[A-Za-z]:\//.test(folder)) folder = folder.slice(1); // Windows: /C:/...
      const quoted = /^[\w./:\\-]+$/.test(folder) ? folder : `'${folder.replace(/'/g, "'\\''")}'`;
      document.getElementById("error-message").textContent =
        "This page was opened from disk (file://), where the browser does not let it load its files. " +
        `Open this folder through a web server: python3 -m http.server -d ${quoted} 8000, then http://localhost:8000/ ` +
        "— or make one file that opens from disk: btfquilt export --single-file page.html BUNDLE.btfc";
      const title = document.getElementById("error-title");
      if (title) title.textContent = "btfquilt viewer: open this page through a web server";
      document.getElementById("error").hidden = false;
      document.title = "btfquilt viewer: open it through a web server";
    },
  );
})();
