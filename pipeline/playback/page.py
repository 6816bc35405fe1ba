"""The standalone playback page: meshcat's viewer, the scene and its animation in one file.

:func:`write_html` writes the scene recorded by an offline visualizer as one HTML page
(meshcat's bundled three.js, the meshes and the animation inlined; it loads nothing from
the network) that plays offline in any browser. :func:`view_controls` is the small panel
the page adds beside meshcat's own controls: one button per named view, the first (*Whole
body*: the camera framing the subject, following its root body along the floor as it
walks, from the start) and the others (*Knee*: the camera jumps to the knee and follows
it), plus a colour legend of the arrows. The same panel is
injected into the live viewer's page (:mod:`pipeline.playback.server`).
"""

from __future__ import annotations

import html as _html
import json
import logging
from collections.abc import Mapping, Sequence
from pathlib import Path

from pipeline.files import atomic_write_bytes

log = logging.getLogger("unloader.playback")

VIEW_DISTANCE = 0.9  # m from the camera to a viewed body (e.g. the knee)

_CONTROLS_JS = """
(function () {
  const VIEWS = __VIEWS__, LEGEND = __LEGEND__, DISTANCE = __DISTANCE__;
  function ready(go) { if (window.viewer && viewer.camera && viewer.controls) go(); else setTimeout(() => ready(go), 100); }
  ready(function () {
    const panel = document.createElement("div");
    panel.id = "unloader-views";
    panel.style.cssText = "position:absolute;left:8px;bottom:8px;z-index:10;font:13px sans-serif;" +
      "background:rgba(255,255,255,0.85);padding:6px 8px;border-radius:4px;max-width:60%";
    const entries = Object.entries(VIEWS);
    let home = null, follow = null, last = null, level = false;
    function bodyPosition(path) {  // in the camera's parent frame (Y up), where OrbitControls work
      const node = viewer.scene_tree.find(["meshcat", "unloader"].concat(path.split("/"))).object;
      const p = viewer.camera.position.clone();
      node.updateWorldMatrix(true, false);
      node.getWorldPosition(p);
      return viewer.camera.parent.worldToLocal(p);
    }
    function place(target, position) {
      viewer.controls.target.copy(target); viewer.camera.position.copy(position);
      viewer.controls.update(); viewer.set_dirty();
    }
    function startFollowing(path, horizontal) { follow = path; level = horizontal; last = bodyPosition(path); }
    function button(label, onclick) {
      const b = document.createElement("button");
      b.textContent = label; b.style.marginRight = "4px"; b.onclick = onclick; panel.appendChild(b); return b;
    }
    entries.forEach(([label, path], index) => {
      button(label, () => {
        if (index === 0 && home) {  // the framing view, moved to where the subject is now
          const offset = bodyPosition(path).sub(home.body);
          offset.y = 0;
          place(home.target.clone().add(offset), home.position.clone().add(offset));
          startFollowing(path, true);
          return;
        }
        const target = bodyPosition(path);
        const away = viewer.camera.position.clone().sub(viewer.controls.target).normalize().multiplyScalar(DISTANCE);
        place(target, target.clone().add(away));
        startFollowing(path, false);
      });
    });
    if (LEGEND.length) {
      const legend = document.createElement("div");
      legend.style.marginTop = "4px";
      legend.innerHTML = LEGEND.map(([label, color]) =>
        '<span style="display:inline-block;margin-right:10px"><span style="display:inline-block;width:10px;height:10px;' +
        'background:' + color + ';margin-right:3px"></span>' + label + '</span>').join("");
      panel.appendChild(legend);
    }
    document.body.appendChild(panel);
    window.unloaderViews = {view: label => [...panel.querySelectorAll("button")].find(b => b.textContent === label).click()};
    function begin() {  // the first view (the whole body) is followed from the start, level
      if (!entries.length) return;
      try {
        home = {target: viewer.controls.target.clone(), position: viewer.camera.position.clone(), body: bodyPosition(entries[0][1])};
        startFollowing(entries[0][1], true);
      } catch (e) { setTimeout(begin, 200); }  // the live page: the scene is still arriving
    }
    begin();
    (function tick() {
      if (follow) {
        try {
          const p = bodyPosition(follow);
          const d = p.clone().sub(last);
          if (level) d.y = 0;  // the whole-body camera glides along the floor, it does not bob
          viewer.controls.target.add(d); viewer.camera.position.add(d); last = p;
          viewer.controls.update(); viewer.set_dirty();
        } catch (e) { /* the node is not there (yet) */ }
      }
      requestAnimationFrame(tick);
    })();
  });
})();
"""


def view_controls(views: Mapping[str, str] | None = None, legend: Sequence[tuple[str, int]] = ()) -> str:
    """The ``<script>`` of the view panel: ``views`` button label → body node (relative to
    /meshcat/unloader, e.g. ``bodies/knee_r``), ``legend`` (label, colour 0xRRGGBB) pairs.

    Example
    -------
    >>> "Knee" in view_controls({"Knee": "bodies/knee_r"}, [("medial", 0xE8590C)])
    True
    """
    script = (_CONTROLS_JS.replace("__VIEWS__", json.dumps(dict(views or {})))
              .replace("__LEGEND__", json.dumps([[label, f"#{color:06x}"] for label, color in legend]))
              .replace("__DISTANCE__", repr(VIEW_DISTANCE)))
    return f"<script>{script}</script>"


def page_html(vis, *, title: str = "unloader", views: Mapping[str, str] | None = None,
              legend: Sequence[tuple[str, int]] = ()) -> str:
    """The standalone page of ``vis``'s scene (see :func:`write_html`), as text."""
    page = vis.static_html().replace("<title>MeshCat</title>", f"<title>{_html.escape(title)}</title>", 1)
    head, sep, tail = page.rpartition("</body>")
    return head + view_controls(views, legend) + sep + tail if sep else page + view_controls(views, legend)


def write_html(vis, path: str | Path, *, title: str = "unloader", views: Mapping[str, str] | None = None,
               legend: Sequence[tuple[str, int]] = ()) -> tuple[Path, int]:
    """Write ``vis``'s scene as one standalone HTML page; (path, size in bytes).

    The page inlines meshcat's three.js viewer and the scene, so it plays offline; ``views``
    and ``legend`` as :func:`view_controls`. The file is written to a temporary name beside
    ``path`` and renamed into place.

    Example
    -------
    >>> from pipeline.playback.scene import offline_visualizer
    >>> path, size = write_html(offline_visualizer(), "/tmp/unloader_empty.html")  # doctest: +SKIP
    """
    path = Path(path)
    payload = page_html(vis, title=title, views=views, legend=legend).encode("utf-8")
    atomic_write_bytes(path, payload)
    log.info("wrote %s (%.0f kB)", path, len(payload) / 1e3)
    return path, len(payload)
