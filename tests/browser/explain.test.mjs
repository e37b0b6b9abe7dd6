// End-to-end test of `fgdyn explain`: generate the report with the CLI, open it in headless
// Chromium (Debian's /usr/bin/chromium, driven by playwright-core), move the step slider,
// switch the ordering, and check the rendered DOM, the console and the network.
//
//   node tests/browser/explain.test.mjs      (after `cargo build -p fgdyn-cli` or cargo test)
//
// FGDYN_BIN overrides the CLI (default: the newer of target/release/fgdyn and
// target/debug/fgdyn); CHROMIUM overrides the browser. The screenshots are test artifacts in
// target/browser/ (explain.png, explain-forward.png).

import { test } from "node:test";
import assert from "node:assert/strict";
import { execFileSync } from "node:child_process";
import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import { fileURLToPath, pathToFileURL } from "node:url";
import { chromium } from "playwright-core";

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "../..");
// Cargo's target folder (CARGO_TARGET_DIR when set, as cargo itself does).
const targetDir = process.env.CARGO_TARGET_DIR
  ? path.resolve(root, process.env.CARGO_TARGET_DIR)
  : path.join(root, "target");
const outDir = path.join(targetDir, "browser");
fs.mkdirSync(outDir, { recursive: true });

function cli() {
  if (process.env.FGDYN_BIN) return process.env.FGDYN_BIN;
  const found = ["release", "debug"]
    .map((p) => path.join(targetDir, p, "fgdyn"))
    .filter((p) => fs.existsSync(p))
    .sort((a, b) => fs.statSync(b).mtimeMs - fs.statSync(a).mtimeMs);
  if (found.length === 0) {
    execFileSync("cargo", ["build", "-p", "fgdyn-cli"], { cwd: root, stdio: "inherit" });
    return path.join(targetDir, "debug", "fgdyn");
  }
  return found[0];
}
const FGDYN = cli();
const fgdyn = (...args) => execFileSync(FGDYN, args, { cwd: root, encoding: "utf8" });
const model = (name) => path.join(root, "models", name);

async function open(htmlFile) {
  const userDataDir = fs.mkdtempSync(path.join(os.tmpdir(), "fgdyn-chromium-"));
  const context = await chromium.launchPersistentContext(userDataDir, {
    executablePath: process.env.CHROMIUM || "/usr/bin/chromium",
    headless: true,
    args: [
      "--headless",
      "--no-sandbox",
      "--disable-gpu",
      "--disable-background-networking",
      "--disable-component-update",
      "--disable-sync",
      "--no-first-run",
    ],
    viewport: { width: 1400, height: 1000 },
  });
  const page = context.pages()[0] ?? (await context.newPage());
  const problems = [];
  const requests = [];
  page.on("console", (m) => {
    if (m.type() === "error") problems.push(`console: ${m.text()}`);
  });
  page.on("pageerror", (e) => problems.push(`page error: ${e.message}`));
  page.on("request", (r) => {
    if (!r.url().startsWith("file:") && !r.url().startsWith("data:")) requests.push(r.url());
  });
  await page.goto(pathToFileURL(htmlFile).href);
  const close = async () => {
    await context.close();
    fs.rmSync(userDataDir, { recursive: true, force: true });
  };
  return { page, problems, requests, close };
}

const text = (page, sel) => page.locator(sel).innerText();
const html = (page, sel) => page.locator(sel).innerHTML();
const edges = (page, sel) =>
  page.locator(`${sel} svg path.forward, ${sel} svg path.backward`).count();

test("explain report of the 3R arm: slider, ordering selector, flops table", async () => {
  const file = path.join(outDir, "explain.html");
  fgdyn("explain", model("rrr.urdf"), "--problem", "inverse", "-o", file);
  const { page, problems, requests, close } = await open(file);
  try {
    // Static content: factor graph and one table row per ordering of the selector.
    assert.equal(await page.locator("#factor-graph-view svg").count(), 1);
    const options = await page.locator("#ordering-select option").evaluateAll((os) =>
      os.map((o) => o.value),
    );
    assert.deepEqual(options, ["rnea", "colamd", "amd", "nd", "md", "natural"]);
    const rows = page.locator("#flops-table tbody tr.ordering-row");
    assert.equal(await rows.count(), options.length);
    for (let i = 0; i < options.length; i++) {
      const row = rows.nth(i);
      assert.equal(await row.getAttribute("data-ordering"), options[i]);
      // The table's flops are those of `fgdyn plan`.
      const plan = JSON.parse(
        fgdyn("plan", model("rrr.urdf"), "--problem", "inverse", "--ordering", options[i], "--json"),
      );
      assert.equal(Number(await row.locator("td.flops").innerText()), plan.flops, options[i]);
      assert.equal(Number(await row.locator("td.fill").innerText()), plan.fill_in, options[i]);
      assert.equal(Number(await row.locator("td.width").innerText()), plan.width, options[i]);
    }
    assert.equal(await page.locator("#ordering-select").inputValue(), "rnea");
    assert.match(await rows.nth(0).getAttribute("class"), /selected/);

    // Step 0: the whole graph, no conditional yet.
    const rnea = JSON.parse(
      fgdyn("plan", model("rrr.urdf"), "--problem", "inverse", "--ordering", "rnea", "--json"),
    );
    const n = rnea.ordering.length; // 9: τ, F, V̇ of 3 joints
    const slider = page.locator("#step-slider");
    assert.equal(await slider.getAttribute("max"), String(n));
    const label0 = await text(page, "#step-label");
    assert.equal(label0.startsWith(`Step 0 of ${n}`), true, label0);
    assert.equal(await edges(page, "#dag-view"), 0);
    const dag0 = await html(page, "#dag-view");
    const graph0 = await html(page, "#graph-view");
    const factors0 = await page.locator("#graph-view svg g.factor").count();
    assert.equal(factors0, 9);

    // Move the slider: the DAG grows, the factor graph shrinks.
    await slider.fill("3");
    const label3 = await text(page, "#step-label");
    assert.equal(label3.startsWith(`Step 3 of ${n} (rnea): eliminate τ₁`), true, label3);
    assert.notEqual(await html(page, "#dag-view"), dag0);
    assert.notEqual(await html(page, "#graph-view"), graph0);
    assert.equal(await edges(page, "#dag-view"), 3); // τ₃|F₃, τ₂|F₂, τ₁|F₁
    assert.equal(await page.locator("#order-list li.current").innerText(), "3. τ₁");
    await page.click("#step-next");
    assert.match(await text(page, "#step-label"), /^Step 4 of /);
    await slider.fill(String(n));
    assert.match(await text(page, "#step-label"), new RegExp(`^Step ${n} of ${n}`));
    assert.equal(await page.locator("#graph-view svg g.factor").count(), 0);
    const nEdges = rnea.conditionals.reduce((s, c) => s + c.parents.length, 0);
    assert.equal(await edges(page, "#dag-view"), nEdges);
    const matrixRnea = await html(page, "#matrix-view");
    const algoRnea = await text(page, "#algorithm-view");
    assert.match(algoRnea, /forward pass/);

    // Switch the ordering: everything follows, the step is kept.
    await page.selectOption("#ordering-select", "natural");
    assert.match(await text(page, "#step-label"), new RegExp(`^Step ${n} of ${n} \\(natural\\)`));
    assert.notEqual(await html(page, "#matrix-view"), matrixRnea);
    assert.notEqual(await text(page, "#algorithm-view"), algoRnea);
    assert.match(await rows.nth(5).getAttribute("class"), /selected/);
    assert.doesNotMatch(await rows.nth(0).getAttribute("class"), /selected/);
    await slider.fill("1");
    const dagNatural1 = await html(page, "#dag-view");
    // A click on a table row selects its ordering too.
    await rows.nth(3).click();
    assert.equal(await page.locator("#ordering-select").inputValue(), "nd");
    assert.match(await text(page, "#step-label"), /^Step 1 of \d+ \(nd\)/);
    assert.notEqual(await html(page, "#dag-view"), dagNatural1);
    for (const id of ["#filled-view", "#tree-view", "#matrix-view"]) {
      assert.equal(await page.locator(`${id} svg`).count(), 1, id);
    }

    await page.selectOption("#ordering-select", "rnea");
    await slider.fill("5");
    await page.screenshot({ path: path.join(outDir, "explain.png"), fullPage: true });
    assert.deepEqual(problems, [], "console errors");
    assert.deepEqual(requests, [], "network requests of a self-contained page");
  } finally {
    await close();
  }
});

test("explain report of forward dynamics compares crba and aba", async () => {
  const file = path.join(outDir, "explain-forward.html");
  fgdyn("explain", model("rrr.urdf"), "--problem", "forward", "-o", file);
  const { page, problems, requests, close } = await open(file);
  try {
    const names = await page
      .locator("#flops-table tbody tr.ordering-row")
      .evaluateAll((rs) => rs.map((r) => r.dataset.ordering));
    assert.deepEqual(names, ["crba", "aba", "colamd", "amd", "nd", "md", "natural"]);
    assert.equal(await page.locator("#ordering-select").inputValue(), "aba");
    await page.selectOption("#ordering-select", "crba");
    await page.locator("#step-slider").fill("6");
    assert.match(await text(page, "#step-label"), /^Step 6 of 9 \(crba\)/);
    await page.screenshot({ path: path.join(outDir, "explain-forward.png") });
    assert.deepEqual(problems, [], "console errors");
    assert.deepEqual(requests, [], "network requests");
  } finally {
    await close();
  }
});

test("explain report of a 100-link chain: a few MB, CRBA's pictures left out with a note", async () => {
  // A generated chain (as tools/scale.py writes them): CRBA's dense mass matrix makes its
  // pictures quadratic in the links, so the report leaves them out unless crba is selected.
  let urdf = '<robot name="chain"><link name="l0"/>';
  for (let k = 1; k <= 100; k++) {
    urdf +=
      `<joint name="j${k}" type="revolute"><parent link="l${k - 1}"/><child link="l${k}"/>` +
      `<origin xyz="0 0.01 0.1"/><axis xyz="${["1 0 0", "0 1 0", "0 0 1"][k % 3]}"/>` +
      `<limit lower="-3" upper="3" effort="10" velocity="10"/></joint>` +
      `<link name="l${k}"><inertial><origin xyz="0.05 0.01 0.02"/><mass value="1"/>` +
      `<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial></link>`;
  }
  const chain = path.join(outDir, "chain100.urdf");
  fs.writeFileSync(chain, urdf + "</robot>");
  const file = path.join(outDir, "explain-chain100.html");
  fgdyn("explain", chain, "--problem", "forward", "-o", file);
  const bytes = fs.statSync(file).size;
  assert.ok(bytes < 8e6, `report of ${bytes} bytes`);
  const { page, problems, requests, close } = await open(file);
  try {
    assert.equal(await page.locator("#ordering-select").inputValue(), "aba");
    assert.ok((await page.locator("#graph-view svg path.factor-edge").count()) > 0);
    await page.selectOption("#ordering-select", "crba");
    assert.match(await text(page, "#graph-view"), /pictures of ordering crba .* left out/);
    assert.match(await text(page, "#matrix-view"), /--ordering crba/);
    await page.locator("#step-slider").fill("3");
    assert.match(await text(page, "#step-label"), /^Step 3 of 300 \(crba\)/);
    await page.selectOption("#ordering-select", "colamd");
    assert.ok((await page.locator("#filled-view svg rect").count()) > 0);
    assert.deepEqual(problems, [], "console errors");
    assert.deepEqual(requests, [], "network requests");
  } finally {
    await close();
  }
});
