// A client of the Foxglove WebSocket protocol, for tests/tests/foxglove.rs: connects with
// @foxglove/ws-protocol's FoxgloveClient (over the `ws` package), subscribes to every channel
// the server advertises and writes one line per event to stdout:
//   advertise<TAB>{the channels as the server advertised them, JSON}
//   open<TAB><the subprotocol the server chose>
//   subscribed<TAB><number of channels>
//   message<TAB><topic><TAB><log time, ns><TAB><the message's bytes as text>
//   close<TAB><code>
// Usage: node foxglove_client.cjs ws://127.0.0.1:PORT   (NODE_PATH: where the packages are)
"use strict";
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

const url = process.argv[2];
if (!url) {
  process.stderr.write("usage: node foxglove_client.cjs ws://HOST:PORT\n");
  process.exit(2);
}
const out = (line) => process.stdout.write(line + "\n");
const decoder = new TextDecoder("utf-8", { fatal: true });
// The Foxglove SDK's servers speak `foxglove.sdk.v1`, the same protocol as this package's
// `foxglove.websocket.v1` under a new name (Foxglove and Lichtblick offer both): offer both.
const ws = new WebSocket(url, ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const topics = new Map(); // subscription id -> topic
client.on("open", () => out("open\t" + ws.protocol));
client.on("serverInfo", (info) => {
  process.stderr.write(`server: ${info.name}, capabilities [${info.capabilities}]\n`);
});
client.on("advertise", (channels) => {
  out("advertise\t" + JSON.stringify(channels));
  for (const ch of channels) {
    topics.set(client.subscribe(ch.id), ch.topic);
  }
  out("subscribed\t" + topics.size);
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  out(`message\t${topics.get(subscriptionId)}\t${timestamp}\t${decoder.decode(bytes)}`);
});
client.on("error", (e) => {
  process.stderr.write(`error: ${e && e.message ? e.message : e}\n`);
});
client.on("close", (event) => {
  out("close\t" + (event && event.code));
  process.exit(0);
});
