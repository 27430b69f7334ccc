/*
 * transition-study skeleton player (plain JavaScript, no build step, no dependencies).
 *
 * Draws a "transition-study/player-clip" version 1 JSON (docs/interfaces.md) on a Canvas 2D:
 * shaded capsule limbs and a shaded head, depth-sorted, over a perspective checkerboard floor
 * with a soft shadow, from a fixed 3/4 camera; the canvas shows a window of that camera's picture
 * framed on the figure, moving at a constant rate over the clip (data-framing="clip": the whole
 * clip at once), whatever the canvas size.
 *
 * Timing follows the clock, not the screen: at time t after the first painted frame the clip
 * frame is floor(t * fps); a 60 Hz and a 144 Hz screen show the same motion in the same time.
 * After one play-through the canvas receives a `clip-ended` CustomEvent (see docs/player.md).
 *
 * Public API: window.TSPlayer = {load, fromUrl, preload, fetchClip, validate, get, isCached,
 * FORMAT, VERSION}; the contract with the study pages is docs/player.md.
 */
(function (global) {
  "use strict";

  var FORMAT = "transition-study/player-clip";
  var VERSION = "1.0.0";
  var FRAME_EPS = 1e-6; // frames; keeps floor(t * fps) from flickering on exact boundaries
  var INTERACTIVE = /^(INPUT|TEXTAREA|SELECT|BUTTON|A|SUMMARY|OPTION|LABEL)$/;

  var STATUS_TEXT = {
    loading: "Loading the animation…",
    ready: "Ready to play.",
    playing: "Playing…",
    paused: "Paused.",
    finished: "Finished.",
    error: "The animation could not be loaded. Please reload the page.",
  };

  // ------------------------------------------------------------------ small vector helpers
  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function add(a, b) { return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]; }
  function scale(a, s) { return [a[0] * s, a[1] * s, a[2] * s]; }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function cross(a, b) {
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  }
  function norm(a) { return Math.sqrt(dot(a, a)); }
  function unit(a) {
    var n = norm(a);
    return n > 1e-12 ? scale(a, 1 / n) : [0, 0, 0];
  }
  function clamp(x, lo, hi) { return x < lo ? lo : x > hi ? hi : x; }
  function rgb(c, alpha) {
    var r = Math.round(clamp(c[0], 0, 255));
    var g = Math.round(clamp(c[1], 0, 255));
    var b = Math.round(clamp(c[2], 0, 255));
    return alpha === undefined ? "rgb(" + r + "," + g + "," + b + ")"
      : "rgba(" + r + "," + g + "," + b + "," + alpha + ")";
  }
  function isoNow() { return new Date().toISOString(); }

  // ------------------------------------------------------------------ clip validation
  function fail(message) { throw new Error("player clip: " + message); }

  function isFiniteNumber(x) { return typeof x === "number" && isFinite(x); }

  /** Check a parsed clip against the version 1 format; throws Error naming the bad field. */
  function validate(clip) {
    if (!clip || typeof clip !== "object") fail("expected a JSON object, got " + typeof clip);
    if (clip.format !== FORMAT) fail("format is " + JSON.stringify(clip.format) + ", expected " + JSON.stringify(FORMAT));
    if (clip.version !== 1) fail("version is " + JSON.stringify(clip.version) + ", expected 1");
    if (typeof clip.clip_id !== "string" || !clip.clip_id) fail("clip_id must be a non-empty string");
    if (!isFiniteNumber(clip.fps) || clip.fps <= 0) fail("fps is " + clip.fps + ", expected a positive number");
    if (clip.up_axis !== undefined && clip.up_axis !== "y") fail("up_axis is " + JSON.stringify(clip.up_axis) + ", expected \"y\"");
    if (!Array.isArray(clip.points) || clip.points.length < 2) fail("points must list at least 2 names");
    var p = clip.points.length;
    if (!Array.isArray(clip.frames) || clip.frames.length < 1) fail("frames must be a non-empty array");
    if (clip.n_frames !== clip.frames.length) fail("n_frames is " + clip.n_frames + " but frames has " + clip.frames.length + " rows");
    for (var f = 0; f < clip.frames.length; f++) {
      var row = clip.frames[f];
      if (!Array.isArray(row) || row.length !== 3 * p) fail("frame " + f + " has " + (row && row.length) + " numbers, expected 3 * " + p + " = " + 3 * p);
      for (var k = 0; k < row.length; k++) {
        if (!isFiniteNumber(row[k])) fail("frame " + f + " value " + k + " is " + row[k] + ", expected a finite number");
      }
    }
    if (!Array.isArray(clip.bones) || clip.bones.length < 1) fail("bones must be a non-empty array of index pairs");
    clip.bones.forEach(function (b, i) {
      if (!Array.isArray(b) || b.length !== 2 || !(b[0] >= 0 && b[0] < p && b[1] >= 0 && b[1] < p) ||
          b[0] !== Math.floor(b[0]) || b[1] !== Math.floor(b[1])) {
        fail("bone " + i + " is " + JSON.stringify(b) + ", expected two point indices in [0, " + (p - 1) + "]");
      }
    });
    if (clip.bone_radius_m !== undefined) {
      if (!Array.isArray(clip.bone_radius_m) || clip.bone_radius_m.length !== clip.bones.length) {
        fail("bone_radius_m must have one radius per bone (" + clip.bones.length + ")");
      }
      clip.bone_radius_m.forEach(function (r, i) {
        if (!isFiniteNumber(r) || r <= 0 || r > 1) fail("bone_radius_m[" + i + "] is " + r + ", expected metres in (0, 1]");
      });
    }
    var b = clip.bounds;
    if (!b || !Array.isArray(b.min) || !Array.isArray(b.max) || b.min.length !== 3 || b.max.length !== 3) {
      fail("bounds must be {min: [x, y, z], max: [x, y, z]}");
    }
    for (var a = 0; a < 3; a++) {
      if (!isFiniteNumber(b.min[a]) || !isFiniteNumber(b.max[a]) || b.min[a] > b.max[a]) {
        fail("bounds axis " + a + " is [" + b.min[a] + ", " + b.max[a] + "], expected min <= max");
      }
    }
    return clip;
  }

  // ------------------------------------------------------------------ fetching and the cache
  var cache = new Map(); // absolute URL -> Promise<clip>

  function absoluteUrl(url) { return new URL(url, global.location.href).href; }

  function sleep(ms) { return new Promise(function (resolve) { setTimeout(resolve, ms); }); }

  function fetchOnce(url) {
    return fetch(url, { credentials: "same-origin", headers: { Accept: "application/json" } })
      .then(function (response) {
        if (!response.ok) {
          var err = new Error("GET " + url + " answered " + response.status);
          err.status = response.status;
          throw err;
        }
        return response.json();
      })
      .then(validate);
  }

  function fetchWithRetry(url, attempts) {
    return fetchOnce(url).catch(function (err) {
      var retryable = err.status === undefined || err.status >= 500 || err.status === 429;
      if (attempts <= 1 || !retryable) throw err;
      return sleep(400 * (4 - attempts)).then(function () { return fetchWithRetry(url, attempts - 1); });
    });
  }

  /** Fetch (once, then from the cache) the clip JSON at url; resolves to the validated clip. */
  function fetchClip(url) {
    var key = absoluteUrl(url);
    if (!cache.has(key)) {
      var promise = fetchWithRetry(key, 3);
      cache.set(key, promise);
      promise.catch(function () { if (cache.get(key) === promise) cache.delete(key); });
    }
    return cache.get(key);
  }

  /** Fetch every clip of a page or study before the first one plays; resolves to the clips. */
  function preload(urls) { return Promise.all((urls || []).map(fetchClip)); }

  // ------------------------------------------------------------------ figure analysis
  var LEFT = /^(left|l[_.\-\s]|l(?=[A-Z])|l(?=(femur|tibia|foot|toe|humerus|radius|wrist|hand|finger|thumb|clavicle|hip|collar|shoulder|elbow|knee|ankle|upleg|leg|arm|forearm|heel)))|([_.\-\s]l|left)$/;
  var RIGHT = /^(right|r[_.\-\s]|r(?=[A-Z])|r(?=(femur|tibia|foot|toe|humerus|radius|wrist|hand|finger|thumb|clavicle|hip|collar|shoulder|elbow|knee|ankle|upleg|leg|arm|forearm|heel)))|([_.\-\s]r|right)$/;

  function sideOf(name) {
    var s = String(name);
    if (LEFT.test(s) || LEFT.test(s.toLowerCase())) return "left";
    if (RIGHT.test(s) || RIGHT.test(s.toLowerCase())) return "right";
    return "centre";
  }

  function findPoint(points, pattern, side) {
    for (var i = 0; i < points.length; i++) {
      if (pattern.test(points[i].toLowerCase()) && sideOf(points[i]) === side) return i;
    }
    return -1;
  }

  /** Mean facing direction (unit, horizontal) from the hips or shoulders, or null. */
  function meanFacing(clip, data) {
    var hipPat = /(upleg|femur|thigh|hip)/;
    var shoulderPat = /(shoulder|humerus|upperarm|^.?arm$|collar|clavicle)/;
    var l = findPoint(clip.points, hipPat, "left");
    var r = findPoint(clip.points, hipPat, "right");
    if (l < 0 || r < 0) {
      l = findPoint(clip.points, shoulderPat, "left");
      r = findPoint(clip.points, shoulderPat, "right");
    }
    if (l < 0 || r < 0) return null;
    var p = clip.points.length;
    var acc = [0, 0, 0];
    for (var f = 0; f < clip.n_frames; f++) {
      var o = f * p * 3;
      var across = [data[o + 3 * l] - data[o + 3 * r], 0, data[o + 3 * l + 2] - data[o + 3 * r + 2]];
      acc = add(acc, unit(cross(across, [0, 1, 0])));
    }
    return norm(acc) > 0.3 * clip.n_frames ? unit(acc) : null;
  }

  /** The principal horizontal axis of the root's trajectory and its extent in metres. */
  function travelAxis(clip, data) {
    var p = clip.points.length;
    var n = clip.n_frames;
    var mx = 0, mz = 0;
    for (var f = 0; f < n; f++) { mx += data[f * p * 3]; mz += data[f * p * 3 + 2]; }
    mx /= n; mz /= n;
    var sxx = 0, szz = 0, sxz = 0;
    for (f = 0; f < n; f++) {
      var dx = data[f * p * 3] - mx, dz = data[f * p * 3 + 2] - mz;
      sxx += dx * dx; szz += dz * dz; sxz += dx * dz;
    }
    var angle = 0.5 * Math.atan2(2 * sxz, sxx - szz);
    var axis = [Math.cos(angle), 0, Math.sin(angle)];
    var lo = Infinity, hi = -Infinity;
    for (f = 0; f < n; f++) {
      var t = (data[f * p * 3] - mx) * axis[0] + (data[f * p * 3 + 2] - mz) * axis[2];
      lo = Math.min(lo, t); hi = Math.max(hi, t);
    }
    return { axis: axis, extent: hi - lo };
  }

  function rotateY(v, angle) {
    var c = Math.cos(angle), s = Math.sin(angle);
    return [c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2]];
  }

  /** The horizontal unit vector from the scene centre toward the camera (a 3/4 view). */
  function viewDirection(clip, data) {
    var facing = meanFacing(clip, data);
    var travel = travelAxis(clip, data);
    if (travel.extent > 1.0) {
      var side = cross([0, 1, 0], travel.axis); // perpendicular to the travel, on the floor
      if (facing && dot(side, facing) < 0) side = scale(side, -1);
      var along = travel.axis;
      if (facing && dot(along, facing) < 0) along = scale(along, -1);
      var a = 30 * Math.PI / 180; // turn from the side view toward the way the figure faces
      return unit(add(scale(side, Math.cos(a)), scale(along, Math.sin(a))));
    }
    var front = facing || [0, 0, 1];
    return unit(rotateY(front, 40 * Math.PI / 180));
  }

  /** Prepare the per-clip figure: radii, colours by body side, the head sphere. */
  function figureOf(clip, data) {
    var p = clip.points.length;
    var isParent = new Array(p).fill(false);
    clip.bones.forEach(function (b) { isParent[b[0]] = true; });
    var radii = clip.bone_radius_m || clip.bones.map(function () { return 0.035; });
    var head = -1;
    clip.bones.forEach(function (b, i) {
      var child = clip.points[b[1]].toLowerCase();
      var parent = clip.points[b[0]].toLowerCase();
      if (!isParent[b[1]] && (child.indexOf("head") >= 0 || parent.indexOf("head") >= 0)) {
        var d = [0, 1, 2].map(function (k) { return data[3 * b[1] + k] - data[3 * b[0] + k]; });
        if (norm(d) < 0.4) head = i; // a head, not a whole figure drawn as one bone
      }
    });
    return {
      radii: radii,
      sides: clip.bones.map(function (b) { return sideOf(clip.points[b[1]]); }),
      headBone: head,
    };
  }

  // ------------------------------------------------------------------ camera
  var UP = [0, 1, 0];
  var ELEVATION = 16 * Math.PI / 180;
  var VFOV = 38 * Math.PI / 180;

  /**
   * A fixed perspective camera for the clip: position from the bounds and a 3/4 view; the
   * focal length and image shift are fitted to the canvas so the bounds fill it with a margin.
   */
  function makeCamera(clip, data, figure, framing) {
    var b = clip.bounds;
    var pad = Math.max.apply(null, figure.radii) + 0.06;
    var lo = [b.min[0] - pad, b.min[1] - 0.02, b.min[2] - pad];
    var hi = [b.max[0] + pad, b.max[1] + pad + 0.08, b.max[2] + pad];
    var target = scale(add(lo, hi), 0.5);
    var horizontal = viewDirection(clip, data);
    var toCamera = unit([horizontal[0] * Math.cos(ELEVATION), Math.sin(ELEVATION), horizontal[2] * Math.cos(ELEVATION)]);
    var forward = scale(toCamera, -1);
    var right = unit(cross(forward, UP));
    var up = cross(right, forward);
    var corners = [];
    for (var i = 0; i < 8; i++) {
      corners.push([i & 1 ? hi[0] : lo[0], i & 2 ? hi[1] : lo[1], i & 4 ? hi[2] : lo[2]]);
    }
    // distance so that the box fits a VFOV x (16:9) frustum: fixed whatever the canvas size
    var tanV = Math.tan(VFOV / 2), tanH = tanV * 16 / 9;
    var dist = 0.5;
    corners.forEach(function (c) {
      var q = sub(c, target);
      var x = Math.abs(dot(q, right)), y = Math.abs(dot(q, up)), z = dot(q, forward);
      dist = Math.max(dist, x / tanH - z, y / tanV - z);
    });
    dist *= 1.3; // a slightly long lens: the figure's size changes less as it walks
    var eye = add(target, scale(toCamera, dist));
    var cam = {
      eye: eye, forward: forward, right: right, up: up, target: target,
      floorY: Math.min(0, b.min[1]), dist: dist, // the format puts the floor at y = 0
      focal: 1, cx: 0, cy: 0, width: 1, height: 1,
    };
    cam.box = imageBox(cam, clip, data, pad);
    cam.track = framing === "clip" ? clipTrack(cam.box) : figureTrack(cam, clip, data, pad);
    cam.nFrames = clip.n_frames;
    return cam;
  }

  /**
   * The image-plane box [x0, x1, y0, y1] (camera x / depth, y / depth) covering every point of
   * every frame, padded by `pad` metres: what the fitted camera must show, whatever the canvas.
   */
  function imageBox(cam, clip, data, pad) {
    var p = clip.points.length, n = clip.n_frames;
    var stride = Math.max(1, Math.floor(n / 240));
    var x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
    var frames = [];
    for (var g = 0; g < n; g += stride) frames.push(g);
    if (frames[frames.length - 1] !== n - 1) frames.push(n - 1); // always the final pose too
    for (var k = 0; k < frames.length; k++) {
      for (var i = 0; i < p; i++) {
        var o = (frames[k] * p + i) * 3;
        var v = toCameraSpace(cam, [data[o], data[o + 1], data[o + 2]]);
        if (v[2] <= NEAR) continue;
        var x = v[0] / v[2], y = v[1] / v[2], r = pad / v[2];
        x0 = Math.min(x0, x - r); x1 = Math.max(x1, x + r);
        y0 = Math.min(y0, y - r); y1 = Math.max(y1, y + r);
      }
    }
    // the feet's shadows and contact with the floor: keep a little floor below the lowest point
    return [x0, x1, y0 - 0.03 * (y1 - y0), y1];
  }

  /**
   * The figure's framing over the clip: a crop window of fixed size whose centre moves at a
   * constant rate (the least-squares line through the figure's image-box centres, frame by
   * frame), just large enough to hold the figure's box in every frame. The picture is that
   * of the fixed camera, cropped: perspective and the cut are untouched, and the window never
   * jumps or accelerates. Returns {ax, bx, ay, by, hx, hy} in image-plane units (centre at
   * frame f: ax + bx f, ay + by f; half width hx, half height hy).
   */
  function figureTrack(cam, clip, data, pad) {
    var p = clip.points.length, n = clip.n_frames;
    var stride = Math.max(1, Math.floor(n / 240));
    var boxes = [];
    for (var f = 0; f < n; f += stride) boxes.push(f);
    if (boxes[boxes.length - 1] !== n - 1) boxes.push(n - 1);
    boxes = boxes.map(function (g) {
      var x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
      for (var i = 0; i < p; i++) {
        var o = (g * p + i) * 3;
        var v = toCameraSpace(cam, [data[o], data[o + 1], data[o + 2]]);
        if (v[2] <= NEAR) continue;
        var x = v[0] / v[2], y = v[1] / v[2], r = pad / v[2];
        x0 = Math.min(x0, x - r); x1 = Math.max(x1, x + r);
        y0 = Math.min(y0, y - r); y1 = Math.max(y1, y + r);
      }
      return { f: g, cx: (x0 + x1) / 2, cy: (y0 - 0.03 * (y1 - y0) + y1) / 2, x0: x0, x1: x1, y0: y0 - 0.03 * (y1 - y0), y1: y1 };
    }).filter(function (b) { return isFinite(b.x0); });
    var m = boxes.length, sf = 0, sff = 0, sx = 0, sfx = 0, sy = 0, sfy = 0;
    boxes.forEach(function (b) { sf += b.f; sff += b.f * b.f; sx += b.cx; sfx += b.f * b.cx; sy += b.cy; sfy += b.f * b.cy; });
    var den = m * sff - sf * sf;
    var bx = den > 0 ? (m * sfx - sf * sx) / den : 0, by = den > 0 ? (m * sfy - sf * sy) / den : 0;
    var ax = (sx - bx * sf) / m, ay = (sy - by * sf) / m;
    var hx = 0, hy = 0;
    boxes.forEach(function (b) {
      var cx = ax + bx * b.f, cy = ay + by * b.f;
      hx = Math.max(hx, cx - b.x0, b.x1 - cx);
      hy = Math.max(hy, cy - b.y0, b.y1 - cy);
    });
    return { ax: ax, bx: bx, ay: ay, by: by, hx: hx, hy: hy };
  }

  /** The whole clip in one fixed window (the framing before figure tracking). */
  function clipTrack(box) {
    return {
      ax: (box[0] + box[1]) / 2, bx: 0, ay: (box[2] + box[3]) / 2, by: 0,
      hx: (box[1] - box[0]) / 2, hy: (box[3] - box[2]) / 2,
    };
  }

  function toCameraSpace(cam, p) {
    var q = sub(p, cam.eye);
    return [dot(q, cam.right), dot(q, cam.up), dot(q, cam.forward)];
  }

  var MAX_BACKGROUND_PX = 8192; // the pre-rendered floor under the moving window, per side

  /**
   * Fit the focal length to a canvas of width x height device pixels so the framing window
   * (cam.track) fills it with a margin, and size the background the window slides over.
   */
  function fitCamera(cam, width, height) {
    var t = cam.track, margin = 0.06;
    var focal = Math.min(width * (1 - 2 * margin) / (2 * t.hx), height * (1 - 2 * margin) / (2 * t.hy));
    // the window's path over the clip, in image-plane units (the window is the canvas)
    var last = Math.max(0, cam.nFrames - 1);
    var cxs = [t.ax, t.ax + t.bx * last], cys = [t.ay, t.ay + t.by * last];
    var spanX = Math.abs(cxs[1] - cxs[0]), spanY = Math.abs(cys[1] - cys[0]);
    // keep the background canvas bounded: zoom out rather than allocate a huge bitmap
    focal = Math.min(focal, (MAX_BACKGROUND_PX - width) / Math.max(spanX, 1e-9),
      (MAX_BACKGROUND_PX - height) / Math.max(spanY, 1e-9));
    cam.focal = focal;
    cam.width = width;
    cam.height = height;
    var x0 = Math.min(cxs[0], cxs[1]) - width / 2 / focal, y1 = Math.max(cys[0], cys[1]) + height / 2 / focal;
    cam.bg = {
      width: Math.ceil(width + focal * spanX), height: Math.ceil(height + focal * spanY),
      cx: -focal * x0, cy: focal * y1,
    };
    cameraAt(cam, 0);
  }

  /** Point the window at clip frame `frame` (sets the image shift cam.cx, cam.cy). */
  function cameraAt(cam, frame) {
    var t = cam.track;
    cam.cx = cam.width / 2 - cam.focal * (t.ax + t.bx * frame);
    cam.cy = cam.height / 2 + cam.focal * (t.ay + t.by * frame);
  }

  var NEAR = 0.05;

  /** Project a camera-space point to [sx, sy, depth] in device pixels. */
  function projectCam(cam, v) {
    return [cam.cx + cam.focal * v[0] / v[2], cam.cy - cam.focal * v[1] / v[2], v[2]];
  }

  function project(cam, p) { return projectCam(cam, toCameraSpace(cam, p)); }

  /** Clip a camera-space polygon to depth > NEAR (Sutherland–Hodgman against one plane). */
  function clipNear(poly) {
    var out = [];
    for (var i = 0; i < poly.length; i++) {
      var a = poly[i], b = poly[(i + 1) % poly.length];
      var ina = a[2] > NEAR, inb = b[2] > NEAR;
      if (ina) out.push(a);
      if (ina !== inb) {
        var t = (NEAR - a[2]) / (b[2] - a[2]);
        out.push([a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, NEAR]);
      }
    }
    return out;
  }

  // ------------------------------------------------------------------ lighting and colours
  var SKY_TOP = [205, 214, 226];
  var SKY_HORIZON = [236, 239, 243];
  var FLOOR_LIGHT = [226, 228, 230];
  var FLOOR_DARK = [203, 207, 213];
  var FOG = SKY_HORIZON;
  var BODY = { centre: [196, 198, 204], left: [104, 146, 214], right: [226, 150, 96] };
  var AMBIENT = 0.38, DIFFUSE = 0.62, SPECULAR = 0.22, SHININESS = 24;
  var TILE_M = 0.5;
  var SHADOW_SCALE = 4; // the shadow is rendered at a quarter of the canvas resolution

  function lightDirection(cam) {
    // key light from above, to the camera's left and a little in front of the figure
    return unit(add(add(scale(UP, 1.25), scale(cam.right, -0.55)), scale(cam.forward, -0.45)));
  }

  function shade(base, n, light, view) {
    var lambert = Math.max(0, dot(n, light));
    var h = unit(add(light, view));
    var spec = Math.pow(Math.max(0, dot(n, h)), SHININESS) * SPECULAR * 255;
    var k = AMBIENT + DIFFUSE * lambert;
    return [base[0] * k + spec, base[1] * k + spec, base[2] * k + spec];
  }

  function fogAt(cam, depth) {
    var start = cam.dist * 0.9, span = cam.dist * 2.2;
    return clamp((depth - start) / span, 0, 1) * 0.92;
  }

  // ------------------------------------------------------------------ the player
  var players = new WeakMap();

  function Player(canvas, options) {
    if (!canvas || typeof canvas.getContext !== "function") {
      throw new TypeError("TSPlayer: expected a <canvas> element, got " + canvas);
    }
    var previous = players.get(canvas);
    if (previous) previous.destroy();
    players.set(canvas, this);
    options = options || {};
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    var replayAttr = canvas.dataset.allowReplay !== undefined ? canvas.dataset.allowReplay : canvas.dataset.replays;
    this.allowReplay = options.allowReplay !== undefined ? !!options.allowReplay : replayAttr === "true";
    this._aspect = (Number(canvas.getAttribute("height")) || 150) / (Number(canvas.getAttribute("width")) || 300);
    this.poster = options.poster !== undefined ? !!options.poster : true;
    this.clip = null;
    this.state = "loading";
    this.playCount = 0;
    this._raf = 0;
    this._destroyed = false;
    this._resetRun();
    this._status = this._statusElement(options.statusElement);
    this._bg = document.createElement("canvas");
    this._shadow = document.createElement("canvas");
    this._shadowSoft = document.createElement("canvas");
    this._onKey = this._onKey.bind(this);
    this._onVisibility = this._onVisibility.bind(this);
    this._tick = this._tick.bind(this);
    this._onResize = this._onResize.bind(this);
    document.addEventListener("keydown", this._onKey);
    document.addEventListener("visibilitychange", this._onVisibility);
    if (global.ResizeObserver) {
      this._observer = new ResizeObserver(this._onResize);
      this._observer.observe(canvas);
    }
    global.addEventListener("resize", this._onResize);
    this._pinIntrinsicWidth();
    if (this.allowReplay && !canvas.hasAttribute("tabindex")) canvas.tabIndex = 0;
    if (!canvas.hasAttribute("role")) canvas.setAttribute("role", "img");
    if (!canvas.dataset.tsLabel) canvas.dataset.tsLabel = canvas.getAttribute("aria-label") || "Animation of a moving figure";
    this._label = canvas.dataset.tsLabel; // the page's label, kept across players on this canvas
    this._watchPixelRatio();
    this._setState("loading");
    var self = this;
    this.ready = new Promise(function (resolve, reject) { self._ready = { resolve: resolve, reject: reject }; });
    this.ready.catch(function () {}); // callers that never await .ready must not see an unhandled rejection
  }

  Player.prototype._statusElement = function (given) {
    if (given) return typeof given === "string" ? document.getElementById(given) : given;
    // the page's hook, else the study page's conventional status line (docs/player.md)
    var ids = [this.canvas.dataset.statusId, this.canvas.getAttribute("aria-describedby"), "player-status"];
    for (var i = 0; i < ids.length; i++) {
      if (ids[i] && document.getElementById(ids[i])) return document.getElementById(ids[i]);
    }
    var el = document.createElement("p");
    el.className = "ts-player-status";
    el.setAttribute("role", "status");
    el.setAttribute("aria-live", "polite");
    this.canvas.insertAdjacentElement("afterend", el);
    this._ownStatus = el;
    return el;
  };

  /**
   * When the canvas's CSS width comes from its width attribute (intrinsic size, e.g. `height:
   * auto; max-width: 100%`), pin that width inline: the backing store is about to grow by the
   * device pixel ratio and would otherwise grow the canvas on the page too.
   */
  Player.prototype._pinIntrinsicWidth = function () {
    var canvas = this.canvas;
    if (canvas.style.width) return;
    var attrWidth = canvas.width, before = canvas.getBoundingClientRect().width;
    if (!(before > 0)) return;
    canvas.width = 1;
    var intrinsic = canvas.getBoundingClientRect().width < before / 2;
    canvas.width = attrWidth;
    if (intrinsic) canvas.style.width = attrWidth + "px";
  };

  Player.prototype._resetRun = function () {
    this._startedAt = null; // ISO time of the first painted frame
    this._t0 = null; // performance-clock ms of the first painted frame (minus earlier play time)
    this._elapsed = 0; // ms of play time when paused
    this._lastFrame = -1;
    this._framesDrawn = 0;
    this._framesDropped = 0;
    this._lastTick = null;
    this._intervals = [];
    this._longestGap = 0;
    this._pausedMs = 0;
    this._pausedSince = null;
    this._interruptions = 0;
  };

  Player.prototype._setState = function (state, text) {
    this.state = state;
    this.canvas.dataset.state = state;
    if (this._status) {
      var message = text || STATUS_TEXT[state];
      if (state === "finished" && this.allowReplay) message = "Finished. Press Space or Play to watch it again.";
      if (state === "paused" && this.allowReplay) message = "Paused. Press Space to continue.";
      this._status.textContent = message;
      this._status.dataset.state = state;
    }
    // the page's own label plus the state (never the clip id: it may name the condition)
    this.canvas.setAttribute("aria-label", this._label + " (" + (text || STATUS_TEXT[state]).replace(/\.$/, "") + ")");
  };

  Player.prototype._setClip = function (clip) {
    validate(clip);
    var p = clip.points.length;
    var data = new Float32Array(clip.n_frames * p * 3);
    for (var f = 0; f < clip.n_frames; f++) data.set(clip.frames[f], f * p * 3);
    this.clip = clip;
    this._data = data;
    this._figure = figureOf(clip, data);
    // data-framing="clip": the whole clip in one fixed window (the figure is small when it
    // travels); default "figure": the window follows the figure at a constant rate
    this._camera = makeCamera(clip, data, this._figure, this.canvas.dataset.framing || "figure");
    this._light = lightDirection(this._camera);
    this._resize(true);
    this._setState("ready");
    if (this.poster) this._draw(0);
    this._ready.resolve(this);
    return this;
  };

  Player.prototype._fail = function (err) {
    this._setState("error");
    this.canvas.dispatchEvent(new CustomEvent("clip-error", {
      bubbles: true, detail: { message: String(err && err.message || err) },
    }));
    this._ready.reject(err);
  };

  // -------------------------------------------------------------- sizing (device pixel ratio)
  Player.prototype._resize = function (force) {
    var canvas = this.canvas;
    var dpr = global.devicePixelRatio || 1;
    var rect = canvas.getBoundingClientRect();
    var cs = global.getComputedStyle(canvas);
    var px = function (name) { return parseFloat(cs.getPropertyValue(name)) || 0; };
    // the content box: the bitmap is stretched over it, not over the border or padding
    var cssW = rect.width - px("border-left-width") - px("border-right-width") - px("padding-left") - px("padding-right");
    var cssH = rect.height - px("border-top-width") - px("border-bottom-width") - px("padding-top") - px("padding-bottom");
    if (!(cssW > 0 && cssH > 0)) { // not laid out: keep the attribute size as the CSS size
      cssW = Number(canvas.getAttribute("width")) || 640;
      cssH = Number(canvas.getAttribute("height")) || 360;
    }
    var w = Math.max(1, Math.round(cssW * dpr)), h = Math.max(1, Math.round(cssH * dpr));
    // height:auto follows the backing store's aspect: keep it exactly so sizing cannot oscillate
    if (Math.abs(h - w * this._aspect) <= 2) h = Math.max(1, Math.round(w * this._aspect));
    if (!force && w === canvas.width && h === canvas.height && dpr === this._dpr) return false;
    canvas.width = w;
    canvas.height = h;
    this._dpr = dpr;
    this._shadow.width = Math.ceil(w / SHADOW_SCALE); this._shadow.height = Math.ceil(h / SHADOW_SCALE);
    this._shadowSoft.width = this._shadow.width; this._shadowSoft.height = this._shadow.height;
    if (this._camera) {
      fitCamera(this._camera, w, h);
      this._renderBackground();
    }
    return true;
  };

  /** A change of devicePixelRatio alone (another monitor, zoom) fires no ResizeObserver. */
  Player.prototype._watchPixelRatio = function () {
    if (!global.matchMedia || this._destroyed) return;
    var self = this;
    var query = global.matchMedia("(resolution: " + (global.devicePixelRatio || 1) + "dppx)");
    var onChange = function () {
      if (query.removeEventListener) query.removeEventListener("change", onChange);
      self._onResize();
      self._watchPixelRatio();
    };
    if (query.addEventListener) query.addEventListener("change", onChange);
    this._unwatchPixelRatio = function () {
      if (query.removeEventListener) query.removeEventListener("change", onChange);
    };
  };

  Player.prototype._onResize = function () {
    if (this._destroyed || !this.clip) return;
    if (this._resize(false) && this.state !== "playing") {
      this._draw(Math.max(0, this._lastFrame));
    }
  };

  // -------------------------------------------------------------- drawing
  Player.prototype._renderBackground = function () {
    var cam = this._camera, saved = [cam.cx, cam.cy, cam.width, cam.height];
    this._bg.width = cam.bg.width;
    this._bg.height = cam.bg.height;
    cam.cx = cam.bg.cx; cam.cy = cam.bg.cy; cam.width = cam.bg.width; cam.height = cam.bg.height;
    try {
      this._paintBackground();
    } finally {
      cam.cx = saved[0]; cam.cy = saved[1]; cam.width = saved[2]; cam.height = saved[3];
    }
  };

  /** Sky, floor and fog of the whole path of the window, into the background canvas. */
  Player.prototype._paintBackground = function () {
    var cam = this._camera, g = this._bg.getContext("2d"), w = cam.width, h = cam.height;
    // horizon: the vanishing line of the floor plane
    var fh = unit([cam.forward[0], 0, cam.forward[2]]);
    var far = toCameraSpace(cam, add(cam.eye, scale(fh, 1e4)));
    var horizonY = cam.cy - cam.focal * far[1] / far[2];
    var sky = g.createLinearGradient(0, 0, 0, Math.max(1, horizonY));
    sky.addColorStop(0, rgb(SKY_TOP));
    sky.addColorStop(1, rgb(SKY_HORIZON));
    g.fillStyle = sky;
    g.fillRect(0, 0, w, h);

    // floor: a large base quad, darker checker tiles over it, then depth fog per screen row
    var c = cam.target, R = 60;
    var floorPoly = this._floorPolygon([[c[0] - R, c[2] - R], [c[0] + R, c[2] - R], [c[0] + R, c[2] + R], [c[0] - R, c[2] + R]]);
    if (!floorPoly) return;
    g.save();
    tracePolygon(g, floorPoly);
    g.clip();
    g.fillStyle = rgb(FLOOR_LIGHT);
    g.fillRect(0, 0, w, h);
    var b = this.clip.bounds, reach = 7;
    var i0 = Math.floor((b.min[0] - reach) / TILE_M), i1 = Math.ceil((b.max[0] + reach) / TILE_M);
    var k0 = Math.floor((b.min[2] - reach) / TILE_M), k1 = Math.ceil((b.max[2] + reach) / TILE_M);
    g.fillStyle = rgb(FLOOR_DARK);
    g.beginPath();
    for (var i = i0; i < i1; i++) {
      for (var k = k0; k < k1; k++) {
        if (((i + k) % 2 + 2) % 2 !== 0) continue;
        var x = i * TILE_M, z = k * TILE_M;
        var tile = this._floorPolygon([[x, z], [x + TILE_M, z], [x + TILE_M, z + TILE_M], [x, z + TILE_M]]);
        if (tile) addPolygon(g, tile);
      }
    }
    g.fill();
    // fog: depth along a floor row is constant (the camera has no roll), so a vertical gradient
    var top = Math.max(0, horizonY), bottom = h;
    if (bottom > top + 1) {
      var fog = g.createLinearGradient(0, top, 0, bottom);
      for (var s = 0; s <= 16; s++) {
        var y = top + (bottom - top) * s / 16;
        var depth = this._floorDepthAtRow(y);
        fog.addColorStop(s / 16, rgb(FOG, depth > 0 ? fogAt(cam, depth) : 0.92));
      }
      g.fillStyle = fog;
      g.fillRect(0, top - 1, w, bottom - top + 1);
    }
    g.restore();
  };

  /** Depth of the floor seen through screen row y (device pixels), or -1 above the horizon. */
  Player.prototype._floorDepthAtRow = function (y) {
    var cam = this._camera;
    var a = (cam.cy - y) / cam.focal; // camera-space ray (0, a, 1)
    var dir = add(cam.forward, scale(cam.up, a));
    if (dir[1] >= -1e-9) return -1;
    var t = (cam.floorY - cam.eye[1]) / dir[1];
    return t;
  };

  /** Project a floor polygon given as [x, z] pairs; null when wholly behind the camera. */
  Player.prototype._floorPolygon = function (xz) {
    var cam = this._camera, y = cam.floorY;
    var poly = clipNear(xz.map(function (q) { return toCameraSpace(cam, [q[0], y, q[1]]); }));
    if (poly.length < 3) return null;
    return poly.map(function (v) { return projectCam(cam, v); });
  };

  function tracePolygon(g, poly) { g.beginPath(); addPolygon(g, poly); }
  function addPolygon(g, poly) {
    g.moveTo(poly[0][0], poly[0][1]);
    for (var i = 1; i < poly.length; i++) g.lineTo(poly[i][0], poly[i][1]);
    g.closePath();
  }

  Player.prototype._point = function (frame, index) {
    var o = (frame * this.clip.points.length + index) * 3, d = this._data;
    return [d[o], d[o + 1], d[o + 2]];
  };

  /** Paint clip frame `frame` (0-based): background, shadow, depth-sorted shaded figure. */
  Player.prototype._draw = function (frame) {
    var clip = this.clip, cam = this._camera, ctx = this.ctx, fig = this._figure;
    if (!clip || !cam) return;
    var self = this;
    var pts = clip.points.map(function (_, i) { return self._point(frame, i); });
    cameraAt(cam, frame);
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.globalAlpha = 1;
    ctx.drawImage(this._bg, Math.round(cam.cx - cam.bg.cx), Math.round(cam.cy - cam.bg.cy));
    this._drawShadow(pts);

    var items = [];
    clip.bones.forEach(function (b, i) {
      var a = pts[b[0]], c = pts[b[1]];
      if (i === fig.headBone) {
        var len = norm(sub(c, a));
        var r = clamp(Math.max(fig.radii[i], 0.6 * len), 0.07, 0.14);
        var centre = add(a, scale(unit(sub(c, a)), Math.min(len, r) * 0.85));
        items.push({ kind: "head", centre: centre, r: r, base: BODY.centre, depth: toCameraSpace(cam, centre)[2] });
      } else {
        var mid = scale(add(a, c), 0.5);
        items.push({ kind: "bone", a: a, b: c, r: fig.radii[i], base: BODY[fig.sides[i]], depth: toCameraSpace(cam, mid)[2] });
      }
    });
    items.sort(function (p, q) { return q.depth - p.depth; });
    items.forEach(function (it) {
      if (it.kind === "head") self._drawSphere(it); else self._drawCapsule(it);
    });
  };

  Player.prototype._drawShadow = function (pts) {
    var clip = this.clip, cam = this._camera, fig = this._figure;
    var g = this._shadow.getContext("2d");
    var L = this._light;
    var ls = unit([L[0] * 0.35, L[1], L[2] * 0.35]); // shadow light: mostly from above
    var y0 = cam.floorY;
    function onFloor(p) {
      var t = (p[1] - y0) / ls[1];
      return [p[0] - ls[0] * t, y0, p[2] - ls[2] * t];
    }
    var x0 = Infinity, x1 = -Infinity, yA = Infinity, yB = -Infinity;
    // drawn at 1/SHADOW_SCALE resolution: the bilinear upscale below makes the edges soft
    g.setTransform(1, 0, 0, 1, 0, 0);
    g.clearRect(0, 0, this._shadow.width, this._shadow.height);
    g.setTransform(1 / SHADOW_SCALE, 0, 0, 1 / SHADOW_SCALE, 0, 0);
    g.strokeStyle = "#000";
    g.fillStyle = "#000";
    g.lineCap = "round";
    clip.bones.forEach(function (b, i) {
      var pa = pts[b[0]], pb = pts[b[1]];
      var height = Math.min(pa[1], pb[1]) - y0;
      var r = i === fig.headBone ? 0.11 : fig.radii[i];
      var sa = project(cam, onFloor(pa)), sb = project(cam, onFloor(pb));
      if (sa[2] <= NEAR || sb[2] <= NEAR) return;
      var widen = 1 + 0.35 * clamp(height, 0, 2); // higher parts cast wider shadows
      var px = cam.focal * r * widen / ((sa[2] + sb[2]) / 2);
      g.lineWidth = Math.max(1, 2 * px);
      g.beginPath();
      g.moveTo(sa[0], sa[1]);
      g.lineTo(sb[0] + 0.01, sb[1]);
      g.stroke();
      x0 = Math.min(x0, sa[0] - px, sb[0] - px); x1 = Math.max(x1, sa[0] + px, sb[0] + px);
      yA = Math.min(yA, sa[1] - px, sb[1] - px); yB = Math.max(yB, sa[1] + px, sb[1] + px);
    });
    if (!(x1 > x0)) return;
    var k = SHADOW_SCALE;
    var blur = clamp(cam.focal * 0.012 / cam.dist / k, 0.8, 3); // low-resolution pixels
    var pad = Math.ceil(3 * blur) + 2;
    var sx = Math.max(0, Math.floor(x0 / k) - pad), sy = Math.max(0, Math.floor(yA / k) - pad);
    var sw = Math.min(this._shadow.width, Math.ceil(x1 / k) + pad) - sx;
    var sh = Math.min(this._shadow.height, Math.ceil(yB / k) + pad) - sy;
    if (sw <= 0 || sh <= 0) return;
    // soften at low resolution (cheap), then scale up smoothly onto the scene
    var soft = this._shadowSoft.getContext("2d");
    soft.clearRect(0, 0, this._shadowSoft.width, this._shadowSoft.height);
    if ("filter" in soft) soft.filter = "blur(" + blur.toFixed(2) + "px)";
    soft.drawImage(this._shadow, sx, sy, sw, sh, sx, sy, sw, sh);
    soft.filter = "none";
    var ctx = this.ctx;
    ctx.save();
    ctx.globalAlpha = 0.4;
    ctx.imageSmoothingEnabled = true;
    ctx.imageSmoothingQuality = "high";
    ctx.drawImage(this._shadowSoft, sx, sy, sw, sh, sx * k, sy * k, sw * k, sh * k);
    ctx.restore();
  };

  Player.prototype._drawCapsule = function (it) {
    var cam = this._camera, ctx = this.ctx, L = this._light;
    var A = project(cam, it.a), B = project(cam, it.b);
    if (A[2] <= NEAR || B[2] <= NEAR) return;
    var mid = scale(add(it.a, it.b), 0.5);
    var axis = unit(sub(it.b, it.a));
    var view = unit(sub(cam.eye, mid));
    var side = cross(axis, view);
    if (norm(side) < 1e-6) side = cam.right;
    side = unit(side);
    var front = unit(cross(side, axis));
    if (dot(front, view) < 0) front = scale(front, -1);
    var M = project(cam, mid), S = project(cam, add(mid, scale(side, it.r)));
    var rpx = cam.focal * it.r / M[2];
    var gx = S[0] - M[0], gy = S[1] - M[1], gl = Math.sqrt(gx * gx + gy * gy);
    if (gl < 1e-6) { gx = -(B[1] - A[1]); gy = B[0] - A[0]; gl = Math.sqrt(gx * gx + gy * gy) || 1; }
    gx = gx / gl * rpx; gy = gy / gl * rpx;
    var grad = ctx.createLinearGradient(M[0] - gx, M[1] - gy, M[0] + gx, M[1] + gy);
    for (var k = 0; k <= 8; k++) {
      var s = -1 + k / 4;
      var n = add(scale(side, s), scale(front, Math.sqrt(Math.max(0, 1 - s * s))));
      grad.addColorStop(k / 8, rgb(shade(it.base, n, L, view)));
    }
    var dx = B[0] - A[0], dy = B[1] - A[1];
    ctx.lineCap = "round";
    ctx.lineJoin = "round";
    ctx.beginPath();
    ctx.moveTo(A[0], A[1]);
    // a zero-length path draws nothing; nudge it so a bone pointing at the camera is a disc
    if (dx * dx + dy * dy < 0.25) ctx.lineTo(A[0] + 0.5, A[1]); else ctx.lineTo(B[0], B[1]);
    ctx.strokeStyle = rgb(scale(it.base, 0.36));
    ctx.lineWidth = 2 * rpx + Math.max(1.2, 0.09 * rpx) * 2;
    ctx.stroke();
    ctx.strokeStyle = grad;
    ctx.lineWidth = 2 * rpx;
    ctx.stroke();
  };

  Player.prototype._drawSphere = function (it) {
    var cam = this._camera, ctx = this.ctx, L = this._light;
    var C = project(cam, it.centre);
    if (C[2] <= NEAR) return;
    var rpx = cam.focal * it.r / C[2];
    var view = unit(sub(cam.eye, it.centre));
    var lateral = sub(L, scale(view, dot(L, view)));
    var H = project(cam, add(it.centre, scale(lateral, it.r * 0.75)));
    var grad = ctx.createRadialGradient(H[0], H[1], rpx * 0.05, C[0], C[1], rpx);
    grad.addColorStop(0, rgb(shade(it.base, L, L, view)));
    grad.addColorStop(0.55, rgb(scale(it.base, AMBIENT + DIFFUSE * 0.55)));
    grad.addColorStop(1, rgb(scale(it.base, AMBIENT * 0.9)));
    ctx.beginPath();
    ctx.arc(C[0], C[1], rpx + Math.max(1.2, 0.09 * rpx), 0, 2 * Math.PI);
    ctx.fillStyle = rgb(scale(it.base, 0.36));
    ctx.fill();
    ctx.beginPath();
    ctx.arc(C[0], C[1], rpx, 0, 2 * Math.PI);
    ctx.fillStyle = grad;
    ctx.fill();
  };

  // -------------------------------------------------------------- playback
  /** Start (or resume) playback; after the end, starts over only when replays are allowed. */
  Player.prototype.play = function () {
    if (this._destroyed || !this.clip) return false;
    if (this.state === "playing") return true;
    if (this.state === "finished") {
      if (!this.allowReplay) return false;
      this._resetRun();
    }
    if (this.state === "paused" && this._pausedSince !== null) {
      this._pausedMs += performance.now() - this._pausedSince;
      this._pausedSince = null;
    }
    this._t0 = null; // set by the next animation frame from the elapsed play time
    this._lastTick = null;
    this._setState("playing");
    this._raf = requestAnimationFrame(this._tick);
    return true;
  };

  /** Pause playback (the clock stops: the remaining frames play after play()). */
  Player.prototype.pause = function () {
    if (this.state !== "playing") return false;
    cancelAnimationFrame(this._raf);
    this._raf = 0;
    this._pausedSince = performance.now();
    this._setState("paused");
    return true;
  };

  /** Play again from the first frame (only when replays are allowed). */
  Player.prototype.replay = function () {
    if (!this.allowReplay || !this.clip) return false;
    cancelAnimationFrame(this._raf);
    this._raf = 0;
    this._resetRun();
    this.state = "ready";
    return this.play();
  };

  Player.prototype.toggle = function () {
    return this.state === "playing" ? this.pause() : this.play();
  };

  Player.prototype._tick = function (timestamp) {
    if (this.state !== "playing" || this._destroyed) return;
    var now = typeof timestamp === "number" && isFinite(timestamp) ? timestamp : performance.now();
    var clip = this.clip;
    if (this._t0 === null) {
      this._t0 = now - this._elapsed;
      if (this._startedAt === null) {
        this._startedAt = isoNow();
        // a new playthrough (the Play button, a replay, the Space key): the page may record it
        this.canvas.dispatchEvent(new CustomEvent("clip-started", {
          bubbles: true, detail: { clip_id: clip.clip_id, started_at: this._startedAt },
        }));
      }
    }
    if (this._lastTick !== null) {
      var gap = now - this._lastTick;
      if (gap > 0) {
        this._intervals.push(gap);
        if (gap > this._longestGap) this._longestGap = gap;
      }
    }
    this._lastTick = now;
    this._elapsed = now - this._t0;
    var frame = Math.floor(this._elapsed * clip.fps / 1000 + FRAME_EPS);
    if (frame >= clip.n_frames) {
      this._finish(now);
      return;
    }
    if (frame !== this._lastFrame) {
      if (frame > this._lastFrame + 1) this._framesDropped += frame - this._lastFrame - 1;
      this._draw(frame);
      this._framesDrawn += 1;
      this._lastFrame = frame;
    }
    this._raf = requestAnimationFrame(this._tick);
  };

  Player.prototype._refreshEstimate = function () {
    var v = this._intervals.slice().sort(function (a, b) { return a - b; });
    if (!v.length) return null;
    var m = v.length % 2 ? v[(v.length - 1) / 2] : (v[v.length / 2 - 1] + v[v.length / 2]) / 2;
    return m > 0 ? Math.round(10000 / m) / 10 : null;
  };

  /** Playback figures so far (the `clip-ended` detail once the clip has ended). */
  Player.prototype.stats = function () {
    var clip = this.clip;
    return {
      clip_id: clip ? clip.clip_id : null,
      n_frames: clip ? clip.n_frames : 0,
      frames_drawn: this._framesDrawn,
      frames_dropped: this._framesDropped,
      started_at: this._startedAt,
      ended_at: this._endedAt || null,
      duration_ms: Math.round(this._elapsed * 10) / 10,
      fps: clip ? clip.fps : null,
      refresh_estimate_hz: this._refreshEstimate(),
      longest_gap_ms: Math.round(this._longestGap * 10) / 10,
      paused_ms: Math.round(this._pausedMs),
      interruptions: this._interruptions,
      play_count: this.playCount,
      css_width: this.canvas.clientWidth,
      css_height: this.canvas.clientHeight,
      device_pixel_ratio: this._dpr || global.devicePixelRatio || 1,
    };
  };

  Player.prototype._finish = function (now) {
    var clip = this.clip;
    if (this._lastFrame < clip.n_frames - 1) {
      this._framesDropped += clip.n_frames - 1 - this._lastFrame;
      this._draw(clip.n_frames - 1); // leave the final pose on screen (not counted as drawn)
      this._lastFrame = clip.n_frames - 1;
    }
    this._elapsed = now - this._t0;
    this._endedAt = isoNow();
    this._raf = 0;
    this.playCount += 1;
    this._setState("finished");
    var detail = this.stats();
    this.lastResult = detail;
    this.canvas.dispatchEvent(new CustomEvent("clip-ended", { bubbles: true, detail: detail }));
  };

  Player.prototype._onKey = function (event) {
    if (!this.allowReplay || this._destroyed || !this.clip) return;
    if (event.key !== " " && event.code !== "Space") return;
    if (event.repeat || event.altKey || event.ctrlKey || event.metaKey) return;
    var t = event.target;
    if (t && t !== this.canvas && (INTERACTIVE.test(t.tagName || "") || t.isContentEditable)) return;
    event.preventDefault();
    if (this.state === "finished") this.replay(); else this.toggle();
  };

  Player.prototype._onVisibility = function () {
    if (document.visibilityState === "hidden" && this.state === "playing") {
      this.pause();
      this._interruptions += 1;
      this._autoPaused = true;
    } else if (document.visibilityState === "visible" && this._autoPaused) {
      this._autoPaused = false;
      if (this.state === "paused") this.play();
    }
  };

  /** Stop and detach: no more frames, events or listeners. */
  Player.prototype.destroy = function () {
    if (this._destroyed) return;
    this._destroyed = true;
    cancelAnimationFrame(this._raf);
    document.removeEventListener("keydown", this._onKey);
    document.removeEventListener("visibilitychange", this._onVisibility);
    global.removeEventListener("resize", this._onResize);
    if (this._observer) this._observer.disconnect();
    if (this._unwatchPixelRatio) this._unwatchPixelRatio();
    if (this._ownStatus && this._ownStatus.parentNode) this._ownStatus.parentNode.removeChild(this._ownStatus);
    if (players.get(this.canvas) === this) players.delete(this.canvas);
  };

  // -------------------------------------------------------------- entry points
  /** A player for an already loaded clip (object or JSON text). Throws on a malformed clip. */
  function load(canvas, clip, options) {
    var player = new Player(canvas, options);
    try {
      player._setClip(typeof clip === "string" ? JSON.parse(clip) : clip);
    } catch (err) {
      player._fail(err);
      throw err;
    }
    if (options && options.autoplay) player.play();
    return player;
  }

  /** A player whose clip is fetched from url (through the preload cache); resolves when ready. */
  function fromUrl(canvas, url, options) {
    var player = new Player(canvas, options);
    return fetchClip(url).then(function (clip) {
      if (player._destroyed) return player;
      player._setClip(clip);
      if (options && options.autoplay) player.play();
      return player;
    }, function (err) {
      player._fail(err);
      throw err;
    });
  }

  global.TSPlayer = {
    VERSION: VERSION,
    FORMAT: FORMAT,
    load: load,
    fromUrl: fromUrl,
    preload: preload,
    fetchClip: fetchClip,
    validate: validate,
    get: function (canvas) { return players.get(canvas) || null; },
    isCached: function (url) { return cache.has(absoluteUrl(url)); },
  };
})(window);
