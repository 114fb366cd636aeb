// Starts `islc lsp` (the path is the `isl.server.path` setting) for .isl files.
const vscode = require("vscode");
const { LanguageClient } = require("vscode-languageclient/node");

let client;

function activate(context) {
  const command = vscode.workspace.getConfiguration("isl").get("server.path", "islc");
  const server = { command, args: ["lsp"] };
  client = new LanguageClient(
    "isl",
    "ISL language server",
    { run: server, debug: server },
    { documentSelector: [{ scheme: "file", language: "isl" }] }
  );
  context.subscriptions.push(client);
  return client.start();
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
