// Starts `rvmon lsp` for .rv files (the command is the setting rvmon.command).
const vscode = require("vscode");
const { LanguageClient } = require("vscode-languageclient/node");

let client;

function activate(context) {
  const [command, ...args] = vscode.workspace.getConfiguration("rvmon").get("command");
  client = new LanguageClient("rvmon", "rvmon", { command, args }, { documentSelector: [{ language: "rvmon" }] });
  client.start();
  context.subscriptions.push(client);
}

function deactivate() {
  return client ? client.stop() : undefined;
}

module.exports = { activate, deactivate };
