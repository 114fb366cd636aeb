// The TextMate grammar run by the engine VS Code uses (vscode-textmate + vscode-oniguruma) on
// every example and stdlib module and on a sample with every kind of token: every
// non-whitespace character gets a scope more specific than `source.isl`, valid files have no
// `invalid.*` token, and sample tokens get the scope they should. Run with `npm test`.
"use strict";
const test = require("node:test");
const assert = require("node:assert/strict");
const fs = require("node:fs");
const path = require("node:path");
const vsctm = require("vscode-textmate");
const oniguruma = require("vscode-oniguruma");

const ext = path.resolve(__dirname, "..");
const repo = path.resolve(ext, "..", "..");

async function loadGrammar() {
  const wasm = fs.readFileSync(require.resolve("vscode-oniguruma/release/onig.wasm"));
  await oniguruma.loadWASM(wasm.buffer.slice(wasm.byteOffset, wasm.byteOffset + wasm.byteLength));
  const registry = new vsctm.Registry({
    onigLib: Promise.resolve({
      createOnigScanner: (patterns) => new oniguruma.OnigScanner(patterns),
      createOnigString: (s) => new oniguruma.OnigString(s),
    }),
    loadGrammar: async (scopeName) => {
      if (scopeName !== "source.isl") return null;
      const file = path.join(ext, "syntaxes", "isl.tmLanguage.json");
      return vsctm.parseRawGrammar(fs.readFileSync(file, "utf8"), file);
    },
  });
  const g = await registry.loadGrammar("source.isl");
  assert.ok(g, "the grammar loads");
  return g;
}

/** Tokens of every line: {line, text, scopes, start}. Columns are UTF-16, as the engine counts. */
function tokenize(grammar, text) {
  let stack = vsctm.INITIAL;
  const out = [];
  text.split("\n").forEach((line, i) => {
    const r = grammar.tokenizeLine(line, stack);
    for (const t of r.tokens) {
      out.push({ line: i, start: t.startIndex, text: line.slice(t.startIndex, t.endIndex), scopes: t.scopes });
    }
    stack = r.ruleStack;
  });
  return out;
}

function islFiles(dir) {
  const out = [];
  for (const e of fs.readdirSync(dir, { withFileTypes: true })) {
    const p = path.join(dir, e.name);
    if (e.isDirectory()) out.push(...islFiles(p));
    else if (e.name.endsWith(".isl")) out.push(p);
  }
  return out.sort();
}

const files = [...islFiles(path.join(repo, "examples")), ...islFiles(path.join(repo, "stdlib"))];

/** The innermost scope of the token covering `needle` (the `nth` occurrence) on a line containing `lineHas`. */
function scopeOf(tokens, lineHas, needle, lines, nth = 0) {
  const li = lines.findIndex((l) => l.includes(lineHas));
  assert.ok(li >= 0, `no line contains ${JSON.stringify(lineHas)}`);
  let col = -1;
  for (let k = 0; k <= nth; k++) col = lines[li].indexOf(needle, col + 1);
  assert.ok(col >= 0, `${JSON.stringify(needle)} not on line ${li}`);
  const toks = tokens.filter((t) => t.line === li && t.start <= col && col < t.start + t.text.length);
  assert.equal(toks.length, 1);
  const t = toks[0];
  assert.equal(t.start + t.text.length >= col + needle.length, true, `${needle} split across tokens: ${JSON.stringify(t)}`);
  return t.scopes[t.scopes.length - 1];
}

/** Every token overlapping `needle` on the line containing `lineHas` has `scope` among its scopes. */
function allIn(tokens, lineHas, needle, lines, scope) {
  const li = lines.findIndex((l) => l.includes(lineHas));
  const col = lines[li].indexOf(needle);
  assert.ok(col >= 0, `${JSON.stringify(needle)} not on line ${li}`);
  const toks = tokens.filter((t) => t.line === li && t.start < col + needle.length && col < t.start + t.text.length);
  assert.ok(toks.length > 0);
  for (const t of toks) assert.ok(t.scopes.includes(scope), `${JSON.stringify(t)} lacks ${scope}`);
}

test("every example and stdlib module is fully scoped, nothing invalid", async () => {
  const grammar = await loadGrammar();
  assert.ok(files.length >= 7, `found ${files.length} .isl files`);
  for (const file of files) {
    const text = fs.readFileSync(file, "utf8");
    const tokens = tokenize(grammar, text);
    for (const t of tokens) {
      if (t.text.trim() === "") continue;
      const where = `${path.relative(repo, file)}:${t.line + 1}:${t.start + 1} ${JSON.stringify(t.text)}`;
      assert.equal(t.scopes[0], "source.isl", where);
      assert.ok(t.scopes.length > 1, `unscoped token ${where}`);
      assert.ok(!t.scopes.some((s) => s.startsWith("invalid.")), `invalid token ${where}: ${t.scopes}`);
    }
    // Every comment line is one comment token from `//` to the end.
    text.split("\n").forEach((line, i) => {
      const k = line.indexOf("//");
      if (k < 0 || line.slice(0, k).includes('"')) return;
      const t = tokens.find((x) => x.line === i && x.start === k);
      assert.ok(t, `${file}:${i + 1}: no token at the comment`);
      assert.ok(t.scopes.includes("comment.line.double-slash.isl"), `${file}:${i + 1}: ${t.scopes}`);
      assert.equal(t.start + t.text.length, line.length);
    });
  }
});

test("tokens of the examples get their scopes", async () => {
  const grammar = await loadGrammar();
  const text = fs.readFileSync(path.join(repo, "examples", "crossing_2d.isl"), "utf8");
  const lines = text.split("\n");
  const tokens = tokenize(grammar, text);
  const s = (lineHas, needle, nth) => scopeOf(tokens, lineHas, needle, lines, nth);
  assert.equal(s("use std::models", "use"), "keyword.control.import.isl");
  assert.equal(s("use std::models", "std::models::single_integrator"), "entity.name.namespace.isl");
  assert.equal(s("grid single_integrator", "grid"), "storage.type.isl");
  assert.equal(s("vehicle A:", "vehicle"), "storage.type.isl");
  assert.equal(s("vehicle A:", "A"), "entity.name.type.isl");
  assert.equal(s("horizon 5 s", "5"), "constant.numeric.isl");
  assert.equal(s("horizon 5 s", "s", 1), "keyword.other.unit.isl");
  assert.equal(s("max_speed = 1.5 m/s", "m/s"), "keyword.other.unit.isl");
  assert.equal(s("x: [-2, 2] m / 41", "m"), "keyword.other.unit.isl");
  assert.equal(s("spec ◇ exit_b", "◇"), "keyword.operator.temporal.isl");
  assert.equal(s("spec ◇ exit_b", "□"), "keyword.operator.temporal.isl");
  assert.equal(s("spec ◇ exit_b", "∧"), "keyword.operator.logical.isl");
  assert.equal(s("spec ◇ exit_b", "¬"), "keyword.operator.logical.isl");
  assert.equal(s("spec eventually exit_a", "eventually"), "keyword.operator.temporal.isl");
  assert.equal(s("spec eventually exit_a", "and"), "keyword.operator.logical.isl");
  assert.equal(s("priority A > B", ">"), "keyword.operator.comparison.isl");
  assert.equal(s("set horizontal = y in", "="), "keyword.operator.arithmetic.isl");
  assert.equal(s("use std::models", "::"), "entity.name.namespace.isl");
  assert.equal(s("A has priority", "//"), "comment.line.double-slash.isl");
  assert.equal(s("set horizontal", ";"), "punctuation.separator.isl");
  assert.equal(s("set horizontal", "["), "punctuation.bracket.isl");
});

test("strings, block comments across lines, astral operators and C-style operators", async () => {
  const grammar = await loadGrammar();
  const text = [
    'use "lanes.isl"; /* a block',
    "   comment over lines */ set s = x ≥ 0 m ∧ 𝐔 y;",
    "const k = 2 * π;",
    "set bad = a && b;",
    "model M { x' = v; }",
  ].join("\n");
  const lines = text.split("\n");
  const tokens = tokenize(grammar, text);
  const s = (lineHas, needle, nth) => scopeOf(tokens, lineHas, needle, lines, nth);
  assert.equal(s("use", '"lanes.isl"'), "string.quoted.double.isl");
  allIn(tokens, "use", "/* a block", lines, "comment.block.isl");
  allIn(tokens, "comment over", "comment over lines */", lines, "comment.block.isl");
  assert.equal(s("comment over", "set"), "storage.type.isl");
  assert.equal(s("comment over", "≥"), "keyword.operator.comparison.isl");
  assert.equal(s("comment over", "m", 2), "keyword.other.unit.isl"); // after `comment`
  // `𝐔` is two UTF-16 units; it is one token with the temporal scope.
  assert.equal(s("comment over", "𝐔"), "keyword.operator.temporal.isl");
  assert.equal(s("const k", "π"), "constant.language.pi.isl");
  assert.equal(s("const k", "*"), "keyword.operator.arithmetic.isl");
  assert.equal(s("set bad", "&&"), "invalid.illegal.operator.isl");
  assert.equal(s("model M", "'"), "keyword.operator.derivative.isl");
});
