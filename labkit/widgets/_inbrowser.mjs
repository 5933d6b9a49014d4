// labkit's dashboards drawn in the browser (labkit/widgets/_inbrowser.py sends this module).
//
// The kernel sends the model once; on every slider move this module evaluates the loop and
// redraws a canvas in the same event, with no kernel round trip (the round trip alone is
// ~50 ms on a 2-core machine; this is well under a 16 ms frame). The numbers are labkit's:
// the step is the same exact zero-order hold on the same grid (balanced Padé-13 matrix
// exponential, as labkit._base.linalg.expm_stack), checked against Python by
// tests/widgets/test_inbrowser.py. The text under the plot (metrics, margins) comes from the
// kernel, which is told the new values without the redraw waiting for it.

// ---- numbers ---------------------------------------------------------------------------

const PADE13 = [64764752532480000, 32382376266240000, 7771770303897600, 1187353796428800,
  129060195264000, 10559470521600, 670442572800, 33522128640, 1323241920, 40840800,
  960960, 16380, 182, 1];
const THETA13 = 5.371920351148152;

const zeros = (n, m) => Array.from({ length: n }, () => new Array(m).fill(0));
const eye = (n) => zeros(n, n).map((row, i) => { row[i] = 1; return row; });

function matmul(a, b) {
  const n = a.length, m = b[0].length, k = b.length;
  const out = zeros(n, m);
  for (let i = 0; i < n; i++)
    for (let p = 0; p < k; p++) {
      const v = a[i][p];
      if (v === 0) continue;
      for (let j = 0; j < m; j++) out[i][j] += v * b[p][j];
    }
  return out;
}

const lincomb = (terms) => {   // Σ c·M over [[c, M], …]
  const n = terms[0][1].length;
  const out = zeros(n, n);
  for (const [c, m] of terms)
    for (let i = 0; i < n; i++) for (let j = 0; j < n; j++) out[i][j] += c * m[i][j];
  return out;
};

function solve(a, b) {   // a⁻¹·b by Gaussian elimination with partial pivoting
  const n = a.length, m = b[0].length;
  const A = a.map((r) => r.slice()), B = b.map((r) => r.slice());
  for (let c = 0; c < n; c++) {
    let p = c;
    for (let r = c + 1; r < n; r++) if (Math.abs(A[r][c]) > Math.abs(A[p][c])) p = r;
    [A[c], A[p]] = [A[p], A[c]];
    [B[c], B[p]] = [B[p], B[c]];
    for (let r = c + 1; r < n; r++) {
      const f = A[r][c] / A[c][c];
      if (f === 0) continue;
      for (let j = c; j < n; j++) A[r][j] -= f * A[c][j];
      for (let j = 0; j < m; j++) B[r][j] -= f * B[c][j];
    }
  }
  for (let c = n - 1; c >= 0; c--)
    for (let j = 0; j < m; j++) {
      let s = B[c][j];
      for (let k = c + 1; k < n; k++) s -= A[c][k] * B[k][j];
      B[c][j] = s / A[c][c];
    }
  return B;
}

// Parlett–Reinsch balancing with powers of two (labkit._base.linalg._balance): a companion
// matrix whose entries span many decades otherwise needs dozens of squarings.
function balance(a) {
  const n = a.length, A = a.map((r) => r.slice()), d = new Array(n).fill(1);
  for (let sweep = 0; sweep < 20; sweep++) {
    let changed = false;
    for (let i = 0; i < n; i++) {
      let c = 0, r = 0;
      for (let k = 0; k < n; k++) if (k !== i) { c += Math.abs(A[k][i]); r += Math.abs(A[i][k]); }
      if (!(c > 0 && r > 0)) continue;
      const f = 2 ** Math.round(0.5 * Math.log2(r / c));
      if (!(c * f + r / f < 0.95 * (c + r))) continue;
      if (f === 1) continue;
      changed = true;
      for (let k = 0; k < n; k++) { A[k][i] *= f; A[i][k] /= f; }
      d[i] *= f;
    }
    if (!changed) break;
  }
  return [A, d];
}

export function expm(a) {
  const n = a.length;
  const [A0, d] = balance(a);
  let norm = 0;
  for (let j = 0; j < n; j++) {
    let s = 0;
    for (let i = 0; i < n; i++) s += Math.abs(A0[i][j]);
    norm = Math.max(norm, s);
  }
  const s = Math.max(0, Math.ceil(Math.log2(norm / THETA13)));
  const A = A0.map((r) => r.map((v) => v / 2 ** s));
  const b = PADE13, I = eye(n);
  const A2 = matmul(A, A), A4 = matmul(A2, A2), A6 = matmul(A4, A2);
  const U = matmul(A, lincomb([[1, matmul(A6, lincomb([[b[13], A6], [b[11], A4], [b[9], A2]]))],
    [b[7], A6], [b[5], A4], [b[3], A2], [b[1], I]]));
  const V = lincomb([[1, matmul(A6, lincomb([[b[12], A6], [b[10], A4], [b[8], A2]]))],
    [b[6], A6], [b[4], A4], [b[2], A2], [b[0], I]]);
  let E = solve(lincomb([[1, V], [-1, U]]), lincomb([[1, V], [1, U]]));
  for (let j = 0; j < s; j++) E = matmul(E, E);
  return E.map((row, i) => row.map((v, j) => v * d[i] / d[j]));
}

const trim = (p) => { let i = 0; while (i < p.length - 1 && p[i] === 0) i++; return p.slice(i); };

export function polymul(a, b) {
  const out = new Array(a.length + b.length - 1).fill(0);
  a.forEach((x, i) => b.forEach((y, j) => { out[i + j] += x * y; }));
  return out;
}

export function polyadd(a, b) {
  const n = Math.max(a.length, b.length);
  const pa = [...new Array(n - a.length).fill(0), ...a], pb = [...new Array(n - b.length).fill(0), ...b];
  return pa.map((x, i) => x + pb[i]);
}

// Roots of a real polynomial (highest power first) by Durand–Kerner, polished by Newton.
export function roots(p) {
  p = trim(p);
  const n = p.length - 1;
  if (n < 1) return [];
  // s = σ·z with σ = max |c_k|^(1/k) (Fujiwara's bound over 2): every root has |z| ≤ 2, and
  // coefficients spanning 20 decades (a Padé delay in the loop) no longer overflow z^n.
  const monic = p.map((v) => v / p[0]);
  const sigma = Math.max(...monic.slice(1).map((v, k) => Math.abs(v) ** (1 / (k + 1)))) || 1;
  const c = monic.map((v, k) => v / sigma ** k);
  let z = Array.from({ length: n }, (_, k) => cpolar(1, 2 * Math.PI * k / n + 0.4));
  const f = (x) => c.reduce((acc, v) => cadd(cmul(acc, x), [v, 0]), [0, 0]);
  for (let it = 0; it < 500; it++) {
    let moved = 0;
    z = z.map((zi, i) => {
      let den = [1, 0];
      z.forEach((zj, j) => { if (j !== i) den = cmul(den, csub(zi, zj)); });
      const step = cdiv(f(zi), den);
      moved = Math.max(moved, Math.hypot(...step) / Math.max(1, Math.hypot(...zi)));
      return csub(zi, step);
    });
    if (moved < 1e-15) break;
  }
  // a real polynomial: snap tiny imaginary parts (a real pole must read as real)
  return z.map(([re, im]) => [sigma * re,
    Math.abs(im) < 1e-9 * Math.max(1e-300, Math.hypot(re, im)) ? 0 : sigma * im]);
}

const cadd = (a, b) => [a[0] + b[0], a[1] + b[1]];
const csub = (a, b) => [a[0] - b[0], a[1] - b[1]];
const cmul = (a, b) => [a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0]];
const cdiv = (a, b) => {
  const d = b[0] * b[0] + b[1] * b[1];
  return [(a[0] * b[0] + a[1] * b[1]) / d, (a[1] * b[0] - a[0] * b[1]) / d];
};
const cpolar = (r, t) => [r * Math.cos(t), r * Math.sin(t)];
export function polyvalc(p, x) { return p.reduce((acc, v) => cadd(cmul(acc, x), [v, 0]), [0, 0]); }

// Unit-step response of num/den, exact on the uniform grid t (zero-order hold, as
// labkit._base.linalg.zoh_filter + lfilter): controllable canonical form (scipy's tf2ss),
// Φ and Γ from one matrix exponential, then x ← Φx + Γ.
export function stepResponse(num, den, t) {
  den = trim(den);
  num = trim(num);
  const n = den.length - 1, a0 = den[0];
  const a = den.map((v) => v / a0);
  const bfull = [...new Array(den.length - num.length).fill(0), ...num.map((v) => v / a0)];
  const D = bfull[0];
  const y = new Float64Array(t.length);
  if (n === 0) { y.fill(D); return y; }
  const C = bfull.slice(1).map((v, i) => v - D * a[i + 1]);
  const h = t[1] - t[0];
  const big = zeros(n + 1, n + 1);
  for (let j = 0; j < n; j++) big[0][j] = -a[j + 1] * h;
  for (let i = 1; i < n; i++) big[i][i - 1] = h;
  big[0][n] = h;
  const e = expm(big);
  const x = new Float64Array(n), next = new Float64Array(n);
  for (let k = 0; k < t.length; k++) {
    let out = D;
    for (let i = 0; i < n; i++) out += C[i] * x[i];
    y[k] = out;
    for (let i = 0; i < n; i++) {
      let s = e[i][n];
      for (let j = 0; j < n; j++) s += e[i][j] * x[j];
      next[i] = s;
    }
    x.set(next);
  }
  return y;
}

// Past `limit` in magnitude a diverging response is NaN from there on (so is a plot's).
function maskDiverged(y, limit) {
  const k = y.findIndex((v) => !(Math.abs(v) <= limit));
  if (k >= 0) y.fill(NaN, k);
  return y;
}

function stable(poles) {
  const scale = Math.max(1, ...poles.map(([re, im]) => Math.hypot(re, im)));
  return poles.every(([re]) => re < -1e-9 * scale);
}

function fmtPole([re, im]) {
  if (Math.abs(im) < 1e-12 * Math.max(1, Math.hypot(re, im))) return g4(re);
  return `${g4(re)} ${im >= 0 ? "+" : "−"} ${g4(Math.abs(im))}j`;
}
const g4 = (v) => String(Number(v.toPrecision(4)));

// Notebook 01: the motor K/((Js+b)(Ls+R)+K·Kb) open loop (1 V step) or under P/PI (unit
// speed-reference step): speed y, voltage u, the motor's and the loop's poles.
export function motorLoop({ R, L, J, b, K, Kb }, mode, kp, ki, t) {
  const gd = polyadd(polymul([J, b], [L, R]), [K * Kb]);
  const gn = [K];
  const motorPoles = roots(gd);
  if (mode === "open loop") {
    return { y: stepResponse(gn, gd, t), u: new Float64Array(t.length).fill(1),
      motorPoles, loopPoles: motorPoles, stable: stable(motorPoles), message: "" };
  }
  const [cn, cd] = mode === "PI" ? [[kp, ki], [1, 0]] : [[kp], [1]];
  const closed = polyadd(polymul(cd, gd), polymul(cn, gn));
  const loopPoles = roots(closed);
  const ok = stable(loopPoles);
  const y = stepResponse(polymul(cn, gn), closed, t);
  const u = stepResponse(polymul(cn, gd), closed, t);
  let message = "";
  if (!ok) {
    // the rightmost pole; of a conjugate pair, the upper one (as the kernel names it)
    const right = Math.max(...loopPoles.map((p) => p[0]));
    const worst = loopPoles.filter((p) => p[0] >= right - 1e-9 * Math.abs(right))
      .reduce((w, p) => (p[1] > w[1] ? p : w));
    message = `the closed loop is ${worst[0] > 0 ? "unstable" : "marginally stable"}: pole at `
      + `${fmtPole(worst)} rad/s (right half-plane or on the imaginary axis)`;
    const limit = 1e3 * Math.max(1, ...y.map((v) => Math.abs(v)).slice(0, 2));
    maskDiverged(y, limit);
    for (let k = 0; k < u.length; k++) if (Number.isNaN(y[k])) u[k] = NaN;
  }
  return { y, u, motorPoles, loopPoles, stable: ok, message };
}

// Notebook 01a: the controller (labkit.widgets._loop_shaping.controller_tf) as polynomials.
export function controller(kind, { kp, ki, kd, K, wz, wp }, N) {
  if (kind === "P") return [[kp], [1]];
  if (kind === "PI") return [[kp, ki], [1, 0]];
  if (kind === "PID") return [[kp + kd * N, kp * N + ki, ki * N], [1, N, 0]];
  return [[K / wz, K], [1 / wp, 1]];
}

// L = C·G on the frequency grid (G(jω) from the kernel), |L|, |S|, |T| in dB, L's unwrapped
// phase, the crossings, and the closed loop's exact step.
export function loopShape(model, kind, gains) {
  const [cn, cd] = controller(kind, gains, model.N);
  const { omega, G_re, G_im, t } = model;
  const n = omega.length;
  const out = { re: new Float64Array(n), im: new Float64Array(n), dbL: new Float64Array(n),
    dbS: new Float64Array(n), dbT: new Float64Array(n), phase: new Float64Array(n) };
  let prev = 0, turns = 0;
  for (let k = 0; k < n; k++) {
    const jw = [0, omega[k]];
    const l = cmul(cdiv(polyvalc(cn, jw), polyvalc(cd, jw)), [G_re[k], G_im[k]]);
    const onePlus = [1 + l[0], l[1]];
    const m = Math.hypot(...l), m1 = Math.hypot(...onePlus);
    out.re[k] = l[0]; out.im[k] = l[1];
    out.dbL[k] = 20 * Math.log10(m);
    out.dbS[k] = -20 * Math.log10(m1);
    out.dbT[k] = 20 * Math.log10(m / m1);
    const angle = Math.atan2(l[1], l[0]);   // numpy.unwrap: steps of more than π are turns
    if (k > 0) {
      const jump = angle - prev;
      if (jump > Math.PI) turns -= 1; else if (jump < -Math.PI) turns += 1;
    }
    prev = angle;
    out.phase[k] = (angle + 2 * Math.PI * turns) * 180 / Math.PI;
  }
  out.ms = Math.max(...out.dbS.map((v) => 10 ** (v / 20)));
  out.mt = Math.max(...out.dbT.map((v) => 10 ** (v / 20)));
  out.wGain = crossing(omega, out.dbL, 0);
  // the phase folded so that −180° (mod 360°) is 0: its crossing is the phase crossover
  out.wPhase = crossing(omega, out.phase.map((p) => (((p + 180) % 360) + 540) % 360 - 180), 0, true);
  const num = polymul(cn, model.num), den = polymul(cd, model.den);
  const closed = polyadd(den, num);
  out.stable = stable(roots(closed));
  out.step = maskDiverged(stepResponse(num, closed, t), 1e3);
  return out;
}

// The first ω where y crosses `level` (log-interpolated); for a phase folded into
// [−180°, 180°) only a crossing from above that is not the fold's jump.
function crossing(omega, y, level, folded = false) {
  for (let k = 1; k < y.length; k++) {
    const a = y[k - 1] - level, b = y[k] - level;
    if (a === 0) return omega[k - 1];
    if (a * b < 0 && !(folded && Math.abs(y[k] - y[k - 1]) > 180)) {
      const f = a / (a - b);
      return omega[k - 1] * (omega[k] / omega[k - 1]) ** f;
    }
  }
  return null;
}

// ---- drawing -----------------------------------------------------------------------------

const COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd"];
const UNSTABLE = "#B00020";

function niceTicks(lo, hi, count = 5) {
  const raw = (hi - lo) / count, mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 2.5, 5, 10].map((f) => f * mag).find((s) => s >= raw) || raw;
  const ticks = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step)
    ticks.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  return ticks;
}

const fmtTick = (v) => String(Number(v.toPrecision(3)));

// Keep lo..hi in view, rescaling only when the data leaves it or fills less than `fill` of
// it (the kernel dashboard's Dashboard.fit), so the axes do not jump on every step.
function fit(view, lo, hi, fill = 0.3, headroom = 0.25) {
  if (!(Number.isFinite(lo) && Number.isFinite(hi))) return view;
  const span = Math.max(hi - lo, 1e-12 * Math.max(1, Math.abs(hi)));
  if (view && view[0] <= lo && hi <= view[1] && span >= fill * (view[1] - view[0])) return view;
  const pad = headroom * span;
  return [lo - (lo < 0 ? pad : 0.05 * span), hi + (hi > 0 ? pad : 0.05 * span)];
}

function finiteRange(arrays) {
  let lo = Infinity, hi = -Infinity;
  for (const a of arrays) for (const v of a) if (Number.isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
  return [lo, hi];
}

class Panel {
  constructor(ctx, box, { xlog = false, title = "", xlabel = "", ylabel = "" } = {}) {
    Object.assign(this, { ctx, box, xlog, title, xlabel, ylabel });
  }

  px(x) {
    const [x0, x1] = this.xlim, f = this.xlog ? (Math.log10(x) - Math.log10(x0)) / (Math.log10(x1) - Math.log10(x0))
      : (x - x0) / (x1 - x0);
    return this.box[0] + f * this.box[2];
  }

  py(y) { const [y0, y1] = this.ylim; return this.box[1] + this.box[3] * (1 - (y - y0) / (y1 - y0)); }

  frame() {
    const { ctx, box } = this;
    const [x, y, w, h] = box;
    ctx.strokeStyle = "#000"; ctx.lineWidth = 1; ctx.fillStyle = "#000";
    ctx.font = "12px sans-serif";
    ctx.strokeRect(x, y, w, h);
    ctx.textAlign = "center"; ctx.textBaseline = "top";
    const xt = this.xlog ? decades(this.xlim) : niceTicks(...this.xlim);
    for (const v of xt) {
      const p = this.px(v);
      ctx.beginPath(); ctx.moveTo(p, y + h); ctx.lineTo(p, y + h + 4); ctx.stroke();
      ctx.fillText(this.xlog ? `1e${Math.round(Math.log10(v))}` : fmtTick(v), p, y + h + 6);
    }
    ctx.textAlign = "right"; ctx.textBaseline = "middle";
    for (const v of niceTicks(...this.ylim)) {
      const p = this.py(v);
      ctx.beginPath(); ctx.moveTo(x - 4, p); ctx.lineTo(x, p); ctx.stroke();
      ctx.fillText(fmtTick(v), x - 6, p);
    }
    ctx.textAlign = "center"; ctx.textBaseline = "bottom";
    ctx.fillText(this.title, x + w / 2, y - 4);
    ctx.textBaseline = "top";
    ctx.fillText(this.xlabel, x + w / 2, y + h + 22);
    ctx.save(); ctx.translate(x - 46, y + h / 2); ctx.rotate(-Math.PI / 2);
    ctx.textBaseline = "bottom"; ctx.fillText(this.ylabel, 0, 0); ctx.restore();
  }

  clip(draw) {
    const { ctx, box } = this;
    ctx.save(); ctx.beginPath(); ctx.rect(...box); ctx.clip(); draw(ctx); ctx.restore();
  }

  line(xs, ys, { color = COLORS[0], width = 1.5, dash = [] } = {}) {
    this.clip((ctx) => {
      ctx.strokeStyle = color; ctx.lineWidth = width; ctx.setLineDash(dash);
      ctx.beginPath();
      let pen = false;
      for (let k = 0; k < ys.length; k++) {
        const v = ys[k], u = xs[k];
        if (!Number.isFinite(v) || !Number.isFinite(u)) { pen = false; continue; }
        const X = this.px(u), Y = this.py(v);
        if (pen) ctx.lineTo(X, Y); else ctx.moveTo(X, Y);
        pen = true;
      }
      ctx.stroke();
    });
  }

  marks(points, { color = COLORS[0], shape = "o" } = {}) {
    this.clip((ctx) => {
      ctx.strokeStyle = color; ctx.lineWidth = 2; ctx.setLineDash([]);
      for (const [re, im] of points) {
        const X = this.px(re), Y = this.py(im);
        ctx.beginPath();
        if (shape === "o") ctx.arc(X, Y, 5, 0, 2 * Math.PI);
        else { ctx.moveTo(X - 5, Y - 5); ctx.lineTo(X + 5, Y + 5); ctx.moveTo(X - 5, Y + 5); ctx.lineTo(X + 5, Y - 5); }
        ctx.stroke();
      }
    });
  }

  text(s, color = UNSTABLE) {
    const { ctx, box } = this;
    ctx.fillStyle = color; ctx.font = "12px sans-serif"; ctx.textAlign = "left"; ctx.textBaseline = "top";
    ctx.fillText(s, box[0] + 6, box[1] + 6, box[2] - 12);
  }
}

function decades([lo, hi]) {
  const out = [];
  for (let e = Math.ceil(Math.log10(lo)); e <= Math.floor(Math.log10(hi)); e++) out.push(10 ** e);
  return out;
}

// ---- the two dashboards ------------------------------------------------------------------

function drawMotor(ctx, model, v, views) {
  const { t } = model;
  const motor = { R: v.R, L: v.L, J: v.J, b: v.b, K: v.K, Kb: v.K };   // Kb follows K
  const now = motorLoop(motor, v.mode, v.kp, v.ki, t);
  const ref = motorLoop(model.nominal, v.mode, v.kp, v.ki, t);
  const closed = v.mode !== "open loop";
  const W = model.width, H = model.height;
  const top = 28, h = H - top - 70;
  const py = new Panel(ctx, [60, top, 0.44 * W - 60, h], { xlabel: "time t (s)", ylabel: "speed ω (rad/s)",
    title: closed ? "closed loop: unit speed-reference step" : "open loop: 1 V step" });
  const pu = new Panel(ctx, [0.44 * W + 60, top, 0.28 * W - 70, h], { xlabel: "time t (s)", ylabel: "voltage u (V)" });
  const pp = new Panel(ctx, [0.72 * W + 60, top, 0.28 * W - 75, h], { xlabel: "real (1/s)", ylabel: "imag (rad/s)", title: "poles" });
  const tRange = [t[0], t[t.length - 1]];
  const [ylo, yhi] = finiteRange([now.y, ref.y, closed ? [1] : []]);
  views.y = fit(views.y, Math.min(0, ylo), yhi);
  const [ulo, uhi] = finiteRange([now.u, ref.u]);
  views.u = fit(views.u, Math.min(0, ulo), uhi);
  const every = [...now.loopPoles, ...now.motorPoles, ...ref.motorPoles];
  const re = every.map((p) => p[0]);
  views.px = fit(views.px, Math.min(...re, 0), Math.max(...re, 0), 0.1);
  const reach = Math.max(...every.map((p) => Math.abs(p[1])), 0.1 * Math.max(...every.map((p) => Math.hypot(...p))));
  views.py = fit(views.py, -reach, reach, 0.1);
  Object.assign(py, { xlim: tRange, ylim: views.y });
  Object.assign(pu, { xlim: tRange, ylim: views.u });
  Object.assign(pp, { xlim: views.px, ylim: views.py });
  ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, W, H);
  [py, pu, pp].forEach((p) => p.frame());
  py.line(t, ref.y, { color: "#b3b3b3", width: 2.5 });
  py.line(t, now.y);
  if (closed) py.line(t, t.map(() => 1), { color: "#000", width: 1, dash: [5, 4] });
  pu.line(t, ref.u, { color: "#b3b3b3", width: 2.5 });
  pu.line(t, now.u);
  pp.marks(ref.motorPoles, { color: "#999" });
  pp.marks(now.motorPoles, { color: COLORS[0] });
  if (closed) pp.marks(now.loopPoles, { color: COLORS[1], shape: "x" });
  if (!now.stable) py.text("UNSTABLE: " + now.message);
  legend(ctx, [["nominal motor", "#b3b3b3"], ["with sliders", COLORS[0]], ["reference", "#000"],
    ["motor poles (o)", COLORS[0]], ["closed-loop poles (x)", COLORS[1]]], H - 18);
  return { y: now.y, u: now.u, loopPoles: now.loopPoles, stable: now.stable };
}

function legend(ctx, items, y) {
  ctx.font = "12px sans-serif"; ctx.textBaseline = "middle"; ctx.textAlign = "left";
  let x = 60;
  for (const [label, color] of items) {
    ctx.fillStyle = color; ctx.fillRect(x, y - 2, 18, 4);
    ctx.fillStyle = "#000"; ctx.fillText(label, x + 22, y);
    x += 32 + ctx.measureText(label).width;
  }
}

function drawLoop(ctx, model, v, views) {
  const s = loopShape(model, v.kind, v);
  const { omega, t } = model;
  const W = model.width, H = model.height;
  const left = 0.6 * W, hh = (H - 148) / 2;   // room for each row's x label and the legend
  const pm = new Panel(ctx, [70, 28, left - 100, hh], { xlog: true, ylabel: "magnitude (dB)",
    title: "Bode: L = C·G, S = 1/(1+L), T = L/(1+L)" });
  const pph = new Panel(ctx, [70, 28 + hh + 60, left - 100, hh], { xlog: true, xlabel: "frequency ω (rad/s)",
    ylabel: "phase of L (°)" });
  const pn = new Panel(ctx, [left + 60, 28, W - left - 80, hh], { xlabel: "real part", ylabel: "imaginary part",
    title: "Nyquist near −1" });
  const ps = new Panel(ctx, [left + 60, 28 + hh + 60, W - left - 80, hh], { xlabel: "time t (s)", ylabel: "output",
    title: "closed-loop step" });
  const wRange = [omega[0], omega[omega.length - 1]];
  const [dlo, dhi] = finiteRange([s.dbL]);
  views.mag = fit(views.mag, Math.max(dlo, -100), Math.min(dhi, 100), 0.2);
  const [plo, phi] = finiteRange([s.phase]);
  views.ph = fit(views.ph, Math.max(Math.min(plo, -190), -400), Math.max(phi, 0), 0.2);
  const [slo, shi] = finiteRange([s.step]);
  views.step = fit(views.step, Number.isFinite(slo) ? Math.min(0, slo) : 0, Number.isFinite(shi) ? Math.max(1, shi) : 1);
  Object.assign(pm, { xlim: wRange, ylim: views.mag });
  Object.assign(pph, { xlim: wRange, ylim: views.ph });
  Object.assign(pn, { xlim: [-3, 1.5], ylim: [-2.5, 1.5] });
  Object.assign(ps, { xlim: [t[0], t[t.length - 1]], ylim: views.step });
  ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, W, H);
  [pm, pph, pn, ps].forEach((p) => p.frame());
  pm.line(omega, model.start_db, { color: "#ccc", width: 2.5 });
  pm.line(wRange, [0, 0], { color: "#666", width: 0.8 });
  pm.line(omega, s.dbL);
  pm.line(omega, s.dbS, { color: COLORS[1], width: 1.2, dash: [6, 4] });
  pm.line(omega, s.dbT, { color: COLORS[2], width: 1.2, dash: [2, 3] });
  pph.line(omega, model.start_phase, { color: "#ccc", width: 2.5 });
  pph.line(wRange, [-180, -180], { color: "#666", width: 0.8 });
  pph.line(omega, s.phase);
  if (s.wGain) pm.line([s.wGain, s.wGain], views.mag, { color: COLORS[3], width: 0.8 });
  if (s.wPhase) pph.line([s.wPhase, s.wPhase], views.ph, { color: COLORS[4], width: 0.8 });
  const circle = Array.from({ length: 201 }, (_, k) => 2 * Math.PI * k / 200);
  pn.line(circle.map(Math.cos), circle.map(Math.sin), { color: "#d9d9d9", width: 1 });
  pn.line([-3, 1.5], [0, 0], { color: "#666", width: 0.8 });
  pn.line([0, 0], [-2.5, 1.5], { color: "#666", width: 0.8 });
  pn.line(s.re, s.im);
  pn.line(s.re, s.im.map((x) => -x), { width: 0.8, dash: [5, 4] });
  pn.line(circle.map((a) => -1 + Math.cos(a) / s.ms), circle.map((a) => Math.sin(a) / s.ms), { color: COLORS[1], width: 1 });
  pn.marks([[-1, 0]], { color: UNSTABLE, shape: "x" });
  ps.line([t[0], t[t.length - 1]], [1, 1], { color: "#000", width: 1, dash: [5, 4] });
  ps.line(t, s.step);
  if (!s.stable) ps.text("UNSTABLE closed loop");
  legend(ctx, [["L at start", "#ccc"], ["|L|", COLORS[0]], ["|S|", COLORS[1]], ["|T|", COLORS[2]],
    ["1/Ms from −1", COLORS[1]]], H - 12);
  return { dbL: s.dbL, phase: s.phase, step: s.step, stable: s.stable, ms: s.ms };
}

// ---- the widget --------------------------------------------------------------------------

function control(spec, values, changed, setters) {
  const row = document.createElement("div");
  row.className = "labkit-control";
  row.style.cssText = "display: flex; align-items: center; gap: 0.5em; margin: 2px 0;";
  const label = document.createElement("label");
  label.className = "widget-label";   // the demo pages' projector CSS sizes these
  label.style.minWidth = "14ex";
  label.textContent = spec.description;
  row.append(label);
  if (spec.type === "toggle") {
    for (const option of spec.options) {
      const button = document.createElement("button");
      button.textContent = option;
      button.className = option === values[spec.name] ? "labkit-on" : "";
      button.style.cssText = "padding: 2px 10px;";
      button.addEventListener("click", () => {
        row.querySelectorAll("button").forEach((b) => { b.className = b === button ? "labkit-on" : ""; });
        changed(spec.name, option);
      });
      row.append(button);
    }
    setters[spec.name] = (v) => row.querySelectorAll("button").forEach((b) => {
      b.className = b.textContent === v ? "labkit-on" : "";
    });
    return row;
  }
  // a log slider moves its exponent, as ipywidgets.FloatLogSlider does
  const input = Object.assign(document.createElement("input"), { type: "range", min: spec.min,
    max: spec.max, step: spec.step, value: Math.log10(values[spec.name]) });
  input.setAttribute("aria-label", spec.description);
  const readout = document.createElement("span");
  readout.className = "labkit-readout";
  const show = (v) => { readout.textContent = Number(v.toPrecision(3)).toString(); };
  show(values[spec.name]);
  const moved = () => {
    const v = 10 ** Number(input.value);
    show(v);
    changed(spec.name, v);
  };
  input.addEventListener("input", moved);
  // JupyterLab's shortcuts cancel an arrow key's default (its command mode), so the slider
  // steps itself, one step per key as an ipywidgets slider does
  input.addEventListener("keydown", (event) => {
    const up = event.key === "ArrowRight" || event.key === "ArrowUp";
    if (!up && event.key !== "ArrowLeft" && event.key !== "ArrowDown") return;
    event.preventDefault();
    event.stopPropagation();
    if (up) input.stepUp(); else input.stepDown();
    moved();
  });
  setters[spec.name] = (v) => { input.value = Math.log10(v); show(v); };
  row.append(input, readout);
  return row;
}

function build({ model, el }, failed) {   // the dashboard in el; failed(error): a redraw threw
  const spec = model.get("spec");
  const values = { ...model.get("values") };
  const root = document.createElement("div");
  root.className = "labkit-dashboard labkit-inbrowser";
  const controls = document.createElement("div");
  controls.className = "labkit-controls";
  const canvas = document.createElement("canvas");
  // the projector style's larger type scales the whole picture (lines, text, margins)
  const scale = spec.scale || 1;
  canvas.width = Math.round(spec.width * scale); canvas.height = Math.round(spec.height * scale);
  canvas.style.width = "100%"; canvas.style.maxWidth = `${canvas.width}px`;
  const status = document.createElement("div");
  status.className = "labkit-status";
  const footer = document.createElement("div");
  footer.innerHTML = spec.footer;
  root.append(controls, canvas, status, footer);
  el.append(root);
  const ctx = canvas.getContext("2d");
  if (!ctx) throw new Error("this browser gives the canvas no 2D context");
  const views = {};
  let frame = 0;
  const redraw = () => {             // after a move: an error hands the plot to the kernel
    try { draw(); } catch (error) { failed(error); }
  };
  const draw = () => {
    ctx.setTransform(scale, 0, 0, scale, 0, 0);
    const shown = (spec.kind === "motor" ? drawMotor : drawLoop)(ctx, spec, values, views);
    frame += 1;
    // for the browser test and benchmark: what was drawn, and when
    root.__labkit = { spec, values: { ...values }, shown };
    canvas.dataset.frame = String(frame);
  };
  let pending = false;
  const changed = (name, value) => {
    values[name] = value;
    redraw();                     // first: the plot does not wait for the kernel
    // Then tell the kernel (it writes the metrics when it has them), once the frame that
    // shows the plot has started: sending costs the page's main thread milliseconds that
    // would otherwise delay that frame. Moves within one frame are sent as one.
    if (pending) return;
    pending = true;
    requestAnimationFrame(() => setTimeout(() => {
      pending = false;
      model.set("values", { ...values });
      model.save_changes();
    }, 0));
  };
  const style = document.createElement("style");
  style.textContent = ".labkit-inbrowser .labkit-on { font-weight: bold; background: #cfe2f3; }"
    + " .labkit-inbrowser input[type=range] { width: 220px; }";
  root.prepend(style);
  const setters = {};
  for (const c of spec.controls) controls.append(control(c, values, changed, setters));
  model.on("change:values", () => {   // the kernel moved a control (a cell, a button)
    const now = model.get("values");
    const moved = Object.keys(now).filter((k) => now[k] !== values[k]);
    if (!moved.length) return;         // our own change coming back
    for (const k of moved) { values[k] = now[k]; setters[k](now[k]); }
    redraw();
  });
  const showStatus = () => { status.innerHTML = model.get("status"); };
  model.on("change:status", showStatus);
  showStatus();
  draw();
}

// The kernel draws the dashboard itself unless it hears "drawn" (labkit/widgets/_inbrowser.py,
// with_fallback); an error is sent at once, so the student does not wait for its timeout.
function render({ model, el }) {
  const failed = (error) => {
    console.error("labkit: the in-browser dashboard failed", error);
    el.textContent = "The in-browser plot failed; the kernel draws it instead.";
    model.send({ labkit: "failed", message: String(error) });
  };
  try {
    build({ model, el }, failed);
    model.send({ labkit: "drawn" });
  } catch (error) {
    failed(error);
  }
}

export default { render };
