// Plays the crash of the report's inline SVG: poses from #motion-data, one frame per
// step of the recorded times; play/pause, a time slider and a speed choice.
"use strict";
(function () {
  const data = JSON.parse(document.getElementById("motion-data").textContent);
  const slider = document.getElementById("time");
  const button = document.getElementById("play");
  const clock = document.getElementById("clock");
  const rate = document.getElementById("rate");
  const last = data.t.length - 1;
  const HOLD = 1.0; // [s] pause on the rest poses before the loop starts again
  let frame = 0;
  let playing = true;
  let clockStart = null; // [ms] wall time at which crash time data.t[0] was shown

  function corners(side, k) {
    const s = data.sides[side];
    const c = Math.cos(s.yaw[k]);
    const n = Math.sin(s.yaw[k]);
    return s.outline.map(([bx, by]) => [s.x[k] + c * bx - n * by, s.y[k] + n * bx + c * by]);
  }

  function show(k) {
    frame = k;
    for (const side of Object.keys(data.sides)) {
      const s = data.sides[side];
      const body = corners(side, k);
      document.getElementById("body-" + side).setAttribute(
        "points", body.map((p) => p[0].toFixed(3) + "," + p[1].toFixed(3)).join(" "));
      const front = document.getElementById("front-" + side);
      front.setAttribute("x1", body[0][0]);
      front.setAttribute("y1", body[0][1]);
      front.setAttribute("x2", body[3][0]);
      front.setAttribute("y2", body[3][1]);
      const path = [];
      for (let j = 0; j <= k; j++) path.push(s.x[j].toFixed(3) + "," + s.y[j].toFixed(3));
      document.getElementById("path-" + side).setAttribute("points", path.join(" "));
    }
    const t = data.t[k];
    const phase = t < 0 ? "approach (extrapolated)" : t < data.stop ? "run-out" : "at rest";
    clock.textContent = "t = " + (t >= 0 ? "+" : "") + t.toFixed(2) + " s, " + phase;
    slider.value = k;
  }

  function tick(now) {
    if (!playing) return;
    const speed = Number(rate.value);
    if (clockStart === null) clockStart = now - (data.t[frame] - data.t[0]) * 1000 / speed;
    const crashTime = data.t[0] + (now - clockStart) * speed / 1000;
    if (crashTime > data.t[last] + HOLD * speed) {
      clockStart = now;
      show(0);
    } else {
      let k = frame;
      if (data.t[k] > crashTime) k = 0;
      while (k < last && data.t[k + 1] <= crashTime) k++;
      if (k !== frame) show(k);
    }
    window.requestAnimationFrame(tick);
  }

  function setPlaying(on) {
    playing = on;
    button.textContent = on ? "Pause" : "Play";
    clockStart = null;
    if (on) {
      if (frame === last) show(0);
      window.requestAnimationFrame(tick);
    }
  }

  button.addEventListener("click", () => setPlaying(!playing));
  slider.addEventListener("input", () => {
    setPlaying(false);
    show(Number(slider.value));
  });
  rate.addEventListener("change", () => { clockStart = null; });
  // a printed page shows the whole crash: paths complete, vehicles at rest
  window.addEventListener("beforeprint", () => {
    setPlaying(false);
    show(last);
  });
  show(0);
  window.requestAnimationFrame(tick);
})();
