// The playground's page: pick a world and an agent, type a spec; the page checks it as you type
// (POST /api/check), then draws the agent's answer (POST /api/view): the numbers of
// `query --json`, and on a navigation grid the spec's reward per cell with the agent's and the
// optimal action per cell, in a port the greedy policy's most likely path step by step. The URL
// holds the world, the agent and the spec. `body[data-ready="1"]` once a view is drawn,
// `body[data-checked="1"]` once the spec's check is shown.

const SVG = "http://www.w3.org/2000/svg";
const $ = (id) => document.getElementById(id);

const state = { worlds: [], seq: 0, timer: null, view: null, play: null };

/** An answer of the API with a status other than 2xx: its status and `error` text. */
class ApiError extends Error {
  constructor(status, message) {
    super(message);
    this.status = status;
  }
}

/** GET `path` (no body) or POST `body` as JSON to it; the parsed answer. */
async function api(path, body) {
  const init = body === undefined ? {} : {
    method: "POST",
    headers: { "content-type": "application/json" },
    body: JSON.stringify(body),
  };
  const r = await fetch(path, init);
  const v = await r.json().catch(() => ({ error: `${r.status} ${r.statusText}` }));
  if (!r.ok) throw new ApiError(r.status, v.error ?? `${r.status} ${r.statusText}`);
  return v;
}

function world() {
  return state.worlds.find((w) => w.id === $("world").value) ?? state.worlds[0];
}

function option(value, text) {
  const o = document.createElement("option");
  o.value = value;
  o.textContent = text;
  return o;
}

function el(name, attrs = {}, text) {
  const e = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

/** An agent's kind and label ("logic curriculum"; "sf-gpi" when its label is its kind). */
function kindAndLabel(a) {
  return a.label === a.kind ? a.kind : `${a.kind} ${a.label}`;
}

/** Fills the agent list and the examples of the chosen world. */
function showWorld(agentName) {
  const w = world();
  const agents = $("agent");
  agents.replaceChildren(...w.agents.map((a) => option(a.name, `${a.name} (${kindAndLabel(a)}, ${a.step} steps)`)));
  if (w.agents.some((a) => a.name === agentName)) agents.value = agentName;
  const ex = $("examples");
  ex.replaceChildren(...w.examples.map((s) => {
    const b = document.createElement("button");
    b.type = "button";
    b.className = "example";
    b.textContent = s;
    b.addEventListener("click", () => {
      $("spec").value = s;
      update();
    });
    return b;
  }));
  $("objectives").textContent = "Objectives: " +
    w.objective_names.map((n, i) => `o${i + 1} ${n}`).join(", ") + ".";
  $("optimal-box").hidden = !w.grid;
  $("port-controls").hidden = w.grid;
}

function writeUrl() {
  const p = new URLSearchParams({ world: world().id, agent: $("agent").value, spec: $("spec").value });
  history.replaceState(null, "", `?${p}`);
}

function fmt(x) {
  return typeof x === "number" ? x.toFixed(4) : "—";
}

function showNumbers(q) {
  for (const k of ["exact", "optimum", "random", "normalised", "sampled"]) $(k).textContent = fmt(q[k]);
  $("agent-step").textContent = q.agent_step;
}

function clearNumbers() {
  for (const k of ["exact", "optimum", "random", "normalised", "sampled", "agent-step"]) $(k).textContent = "";
}

/** Checks the spec, then draws the view; a later call supersedes an earlier one. */
async function update() {
  clearTimeout(state.timer);
  const seq = ++state.seq;
  const spec = $("spec").value;
  const w = world();
  document.body.dataset.ready = "0";
  document.body.dataset.checked = "0";
  writeUrl();
  $("error").textContent = "";
  const check = $("check");
  try {
    const c = await api("/api/check", { spec, objectives: w.objectives });
    if (seq !== state.seq) return;
    check.className = "";
    check.textContent = `${c.canonical}    (length ${c.length}, ${c.tokens} tokens)`;
  } catch (e) {
    if (seq !== state.seq) return;
    check.className = "bad";
    check.textContent = e.message;
    document.body.dataset.checked = "1";
    clearNumbers();
    return;
  }
  document.body.dataset.checked = "1";
  try {
    const v = await api("/api/view", { agent: $("agent").value, spec });
    if (seq !== state.seq) return;
    state.view = v;
    if (v.map.kind === "port") {
      // A new path is shown whole; the slider then replays it.
      $("step").max = Math.max(v.map.path.length - 1, 0);
      $("step").value = $("step").max;
    }
    showNumbers(v.query);
    draw();
    document.body.dataset.ready = "1";
  } catch (e) {
    if (seq !== state.seq) return;
    $("error").textContent = e.message;
  }
}

/** Schedules an update shortly after the last keystroke. */
function typed() {
  clearTimeout(state.timer);
  state.timer = setTimeout(update, 150);
}

// Heat map colours (viridis, five stops).
const STOPS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];

function heat(t) {
  const x = Math.min(Math.max(t, 0), 1) * (STOPS.length - 1);
  const i = Math.min(Math.floor(x), STOPS.length - 2);
  const f = x - i;
  const c = STOPS[i].map((a, k) => Math.round(a + (STOPS[i + 1][k] - a) * f));
  return `rgb(${c.join(",")})`;
}

/** An arrow for direction `d` (0 up, 1 down, 2 left, 3 right) in the cell at (x, y). */
function arrow(x, y, cell, d, cls) {
  const angle = [270, 90, 180, 0][d];
  const s = cell / 2.6;
  const path = `M ${-s} ${-s * 0.18} L ${s * 0.25} ${-s * 0.18} L ${s * 0.25} ${-s * 0.5} ` +
    `L ${s} 0 L ${s * 0.25} ${s * 0.5} L ${s * 0.25} ${s * 0.18} L ${-s} ${s * 0.18} Z`;
  return el("path", {
    class: `arrow ${cls}`,
    d: path,
    transform: `translate(${x + cell / 2} ${y + cell / 2}) rotate(${angle})`,
  });
}

function cellSize(n) {
  return Math.max(14, Math.min(48, Math.floor(440 / n)));
}

/** One grid panel: the reward heat map, the map's roads and hazards, the arrows. */
function gridPanel(svg, m, x0, title, actions, cls, marked) {
  const cell = cellSize(m.size);
  const y0 = 20;
  svg.append(el("text", { x: x0, y: 14, class: "title" }, title));
  const lo = Math.min(...m.rewards);
  const hi = Math.max(...m.rewards);
  for (let c = 0; c < m.size * m.size; c++) {
    const x = x0 + (c % m.size) * cell;
    const y = y0 + Math.floor(c / m.size) * cell;
    const t = hi > lo ? (m.rewards[c] - lo) / (hi - lo) : 0.5;
    svg.append(el("rect", { x, y, width: cell, height: cell, fill: heat(t), stroke: "#fff", "stroke-width": 0.5 }));
    const kind = m.rows[Math.floor(c / m.size)][c % m.size];
    if (kind === "#") {
      svg.append(el("rect", { x: x + 2, y: y + 2, width: cell - 4, height: cell - 4, fill: "none", stroke: "#bbb", "stroke-width": 1, "stroke-dasharray": "3 2" }));
    } else if (kind === "H") {
      const a = cell * 0.1;
      const b = cell * 0.9;
      svg.append(el("path", { d: `M ${x + a} ${y + a} L ${x + b} ${y + b} M ${x + b} ${y + a} L ${x + a} ${y + b}`, stroke: "#ff3b3b", "stroke-width": 2, opacity: 0.85 }));
    }
    svg.append(arrow(x, y, cell, actions[c], cls));
  }
  for (const c of marked) {
    svg.append(el("rect", { class: "differ", x: x0 + (c % m.size) * cell + 1.5, y: y0 + Math.floor(c / m.size) * cell + 1.5, width: cell - 3, height: cell - 3 }));
  }
  return [m.size * cell, y0 + m.size * cell];
}

function drawGrid(svg, m) {
  const optimal = $("show-optimal").checked;
  const [w, h] = gridPanel(svg, m, 0, "the agent's greedy action", m.agent, "agent", m.differ);
  let width = w;
  if (optimal) {
    const [w2] = gridPanel(svg, m, w + 24, "an optimal action (t = 0)", m.optimal, "optimal", []);
    width = w + 24 + w2;
  }
  const lo = Math.min(...m.rewards).toFixed(3);
  const hi = Math.max(...m.rewards).toFixed(3);
  $("legend").textContent = `Colour: the spec's reward per cell, from ${lo} (dark) to ${hi} (yellow); ` +
    `dashed outlines: roads; red crosses: hazards. Magenta outline: the agent's action differs ` +
    `from the optimal one (${m.differ.length} of ${m.size * m.size} cells; the optimal policy ` +
    `depends on the time step, shown at its start).`;
  return [width, h];
}

function drawPort(svg, m, q) {
  const cell = cellSize(m.size);
  const y0 = 20;
  const steps = m.path.length;
  const slider = $("step");
  slider.max = Math.max(steps - 1, 0);
  const upto = Math.min(Number(slider.value), steps - 1);
  svg.append(el("text", { x: 0, y: 14, class: "title" }, "the greedy policy's most likely path from the start"));
  const fills = { wall: "#888", item: "#e8f6e8", enemy: "#fbe4e4", none: "#fff" };
  for (let c = 0; c < m.size * m.size; c++) {
    const x = (c % m.size) * cell;
    const y = y0 + Math.floor(c / m.size) * cell;
    const mark = m.marks[c];
    svg.append(el("rect", { x, y, width: cell, height: cell, fill: fills[mark] ?? "#fff", stroke: "#ccc", "stroke-width": 0.5 }));
    if (mark === "item") {
      svg.append(el("rect", { x: x + 1.5, y: y + 1.5, width: cell - 3, height: cell - 3, fill: "none", stroke: "#2a2", "stroke-width": 1.5 }));
    } else if (mark === "enemy") {
      const a = cell * 0.2;
      const b = cell * 0.8;
      svg.append(el("path", { d: `M ${x + a} ${y + a} L ${x + b} ${y + b} M ${x + b} ${y + a} L ${x + a} ${y + b}`, stroke: "#c00", "stroke-width": 1.5 }));
    }
  }
  m.objectives.forEach((o, i) => {
    for (const c of o.cells) {
      svg.append(el("text", { x: (c % m.size) * cell + 2, y: y0 + Math.floor(c / m.size) * cell + 10, class: "label" }, `o${i + 1}`));
    }
  });
  // The path up to the chosen step: a line through the cells, the latest action in each cell.
  const centre = (c) => [(c % m.size) * cell + cell / 2, y0 + Math.floor(c / m.size) * cell + cell / 2];
  const shown = m.path.slice(0, upto + 1);
  if (shown.length > 1) {
    svg.append(el("polyline", { points: shown.map((p) => centre(p.cell).join(",")).join(" "), fill: "none", stroke: "#36c", "stroke-width": 2, opacity: 0.6 }));
  }
  const last = new Map();
  for (const p of shown) last.set(p.cell, p.direction);
  for (const [c, d] of last) svg.append(arrow((c % m.size) * cell, y0 + Math.floor(c / m.size) * cell, cell, d, "agent"));
  if (shown.length > 0) {
    const [cx, cy] = centre(shown[shown.length - 1].cell);
    svg.append(el("circle", { cx, cy, r: cell / 5, fill: "#36c", class: "position" }));
    const s = q.likely_path[upto];
    $("step-text").textContent = `step ${upto} of ${steps - 1}: observation [${s.observation.join(", ")}], ` +
      `action ${s.action}, reward [${s.reward.map((r) => r.toFixed(3)).join(", ")}]` +
      (s.terminated ? " (the episode ends)" : "");
  }
  $("legend").textContent = `Grey: walls; green: items; red crosses: enemies; oN: the cells objective N counts. ` +
    `The agent's policy acts in the ${q.reached_states} states it reaches; a port's optimal policy depends ` +
    `on the time step, so only the optimum's value is shown.`;
  return [m.size * cell, y0 + m.size * cell];
}

/** Draws the current view into the SVG. */
function draw() {
  const v = state.view;
  if (!v) return;
  const svg = $("map");
  svg.replaceChildren();
  const [drawn, h] = v.map.kind === "grid" ? drawGrid(svg, v.map) : drawPort(svg, v.map, v.query);
  // Wide enough for the panel's title.
  const w = Math.max(drawn, 340);
  svg.setAttribute("width", w);
  svg.setAttribute("height", h);
  svg.setAttribute("viewBox", `0 0 ${w} ${h}`);
}

function togglePlay() {
  if (state.play) {
    clearInterval(state.play);
    state.play = null;
    $("play").textContent = "play";
    return;
  }
  const slider = $("step");
  if (Number(slider.value) >= Number(slider.max)) slider.value = 0;
  $("play").textContent = "pause";
  state.play = setInterval(() => {
    if (Number(slider.value) >= Number(slider.max)) {
      togglePlay();
      return;
    }
    slider.value = Number(slider.value) + 1;
    draw();
  }, 200);
}

async function main() {
  try {
    state.worlds = (await api("/api/agents")).worlds;
  } catch (e) {
    $("error").textContent = `cannot list the agents: ${e.message}`;
    return;
  }
  const params = new URLSearchParams(location.search);
  $("world").replaceChildren(...state.worlds.map((w) => option(w.id, `${w.env}, ${w.objectives} objectives`)));
  const wanted = state.worlds.find((w) => w.id === params.get("world") ||
    w.agents.some((a) => a.name === params.get("agent")));
  if (wanted) $("world").value = wanted.id;
  showWorld(params.get("agent"));
  $("spec").value = params.get("spec") ?? world().examples[0] ?? "o1";
  $("world").addEventListener("change", async () => {
    showWorld();
    // Keep the spec where the new world reads it; else its first example.
    const w = world();
    const ok = await api("/api/check", { spec: $("spec").value, objectives: w.objectives }).then(() => true, () => false);
    if (!ok && w.examples.length > 0) $("spec").value = w.examples[0];
    update();
  });
  $("agent").addEventListener("change", update);
  $("spec").addEventListener("input", typed);
  $("show-optimal").addEventListener("change", draw);
  $("step").addEventListener("input", draw);
  $("play").addEventListener("click", togglePlay);
  update();
}

main();
